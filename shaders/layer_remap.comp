#version 460
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

layout(set = 0, binding = 0, rgba32f) uniform readonly image2DArray src;
layout(set = 0, binding = 1, rgba32f) uniform writeonly image2DArray dst;

// Reads the layers in reverse order and remaps each texel (see common.glsl).
void main() {
    ivec3 p = ivec3(gl_GlobalInvocationID);
    ivec3 size = imageSize(dst);
    // The grid is rounded up to 8x8 tiles: skip the overhang.
    if (any(greaterThanEqual(p, size))) {
        return;
    }
    int src_layer = size.z - 1 - p.z;
    vec4 c = imageLoad(src, ivec3(p.xy, src_layer));
    imageStore(dst, p, remap_texel(c, p.z));
}
