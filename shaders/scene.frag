#version 460
#extension GL_EXT_multiview : require
// Linear radiance of the nearest surface; with `fused`, already weighted by
// this view's plane (the depth filter folded into the scene pass).

#include "scene_common.glsl"
#define DEPTH_FILTER_SET 0
#define DEPTH_FILTER_BINDING 4
#include "depth_filter.glsl"

layout(location = 0) in vec3 v_normal;
layout(location = 1) in vec3 v_colour;
layout(location = 2) in vec2 v_uv;
#ifdef SPECULAR
layout(location = 3) in vec3 v_world;
#endif
layout(location = 0) out vec4 out_radiance;

#ifdef TEXTURES
// Built only when the scene has diffuse maps: the object's map (sRGB image,
// so texels come back linear), one set per map bound per draw.
layout(set = 1, binding = 0) uniform sampler2D diffuse_map;
#endif

void main() {
    ObjectData o = objects[pc.object];
    // Gain 1 and mean 0 (as loaded) leave the vertex radiance as it is, exactly.
    vec3 v = o.contrast_mean + o.contrast_gain * (v_colour - o.contrast_mean);
    vec3 c = o.colour_checker.rgb * v;
#ifdef CHECKER
    // Built only when some object of the scene is textured.
    float squares = o.colour_checker.w;
    if (squares > 0.0) {
        vec2 cell = floor(v_uv * squares);
        c *= mod(cell.x + cell.y, 2.0) < 0.5 ? 1.0 : 0.25;
    }
#endif
#ifdef TEXTURES
    if (o.texture != NO_TEXTURE) {
        // uv (0, 0) is the map's lower left (OBJ's convention); row 0 is its top.
        c *= texture(diffuse_map, vec2(v_uv.x, 1.0 - v_uv.y)).rgb;
    }
#endif
    if (o.unlit == 0u) {
        vec3 n = normalize(v_normal);
        n = gl_FrontFacing ? n : -n;
        vec3 l = -lighting.light_dir.xyz;
        float lambert = max(dot(n, l), 0.0);
        c *= lighting.ambient.rgb + lighting.light.rgb * lambert;
#ifdef SPECULAR
        // Blinn-Phong, built only when some material is specular. The half
        // vector looks from this view's own eye: the eyes see different
        // highlights.
        vec3 ks = o.specular_shininess.rgb;
        if (lambert > 0.0 && max(ks.r, max(ks.g, ks.b)) > 0.0) {
            vec3 e = views[pc.view_base + gl_ViewIndex].eye_position.xyz;
            vec3 h = normalize(l + normalize(e - v_world));
            c += ks * lighting.light.rgb * pow(max(dot(n, h), 0.0), o.specular_shininess.w);
        }
#endif
    }
    if (pc.fused != 0u) {
        c *= plane_weight(views[pc.view_base + gl_ViewIndex].plane, gl_FragCoord.z);
    }
    out_radiance = vec4(c, 1.0);
}
