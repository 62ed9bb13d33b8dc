#version 460
// Depth-filter pass: each layer's radiance times its plane's weight at the
// stored depth, in place. One dispatch per layer, sized to its rectangle.

layout(local_size_x = 8, local_size_y = 8) in;

#ifndef LAYER_FORMAT
#define LAYER_FORMAT rgba16f
#endif

#define DEPTH_FILTER_SET 0
#define DEPTH_FILTER_BINDING 0
#include "depth_filter.glsl"

layout(set = 0, binding = 1, LAYER_FORMAT) uniform image2DArray radiance;
layout(set = 0, binding = 2) uniform sampler2DArray depth;

layout(push_constant) uniform Push {
    uvec2 size;
    uint layer;
    uint plane;
} pc;

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.size.x || p.y >= pc.size.y) {
        return;
    }
    ivec3 at = ivec3(p, pc.layer);
    float s = texelFetch(depth, at, 0).r;
    vec4 c = imageLoad(radiance, at);
    imageStore(radiance, at, vec4(c.rgb * plane_weight(pc.plane, s), c.a));
}
