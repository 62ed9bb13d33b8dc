// Buffers shared by the scene pass's vertex and fragment shaders.

struct Vertex {
    float px, py, pz;
    float nx, ny, nz;
    float r, g, b;
    float u, v;
};

struct ViewData {
    mat4 matrix;   // head frame -> clip, folded onto the view's rectangle
    vec4 eye_position;  // this view's eye, head frame (m)
    uint plane;
    uint eye;
    uint pad0;
    uint pad1;
};

struct ObjectData {
    mat4 model;
    mat4 normal;           // inverse transpose of the model's 3x3
    vec4 colour_checker;   // rgb, checker squares per uv unit
    vec4 specular_shininess;  // Blinn-Phong Ks, exponent
    uint unlit;
    uint texture;          // index of its diffuse map, or NO_TEXTURE
    float contrast_gain;   // vertex radiance v -> mean + gain (v - mean): a
    float contrast_mean;   // `set` contrast (src/scene/adjust.rs); 1 and 0 as loaded
};

#define NO_TEXTURE 0xffffffffu

layout(std430, set = 0, binding = 0) readonly buffer Vertices { Vertex vertices[]; };
layout(std430, set = 0, binding = 1) readonly buffer Views { ViewData views[]; };
layout(std430, set = 0, binding = 2) readonly buffer Objects { ObjectData objects[]; };
layout(std140, set = 0, binding = 3) uniform Lighting {
    vec4 light_dir;   // direction the light travels
    vec4 light;
    vec4 ambient;
} lighting;

layout(push_constant) uniform Push {
    uint object;
    uint view_base;  // first view of this multiview pass
    uint fused;      // apply the depth filter here (1) or leave it to its pass (0)
} pc;
