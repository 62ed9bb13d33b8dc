#version 460
// Present pass, compute form: one dispatch per tile. Each monitor pixel of the
// tile is mapped back to its layer (inverse alignment homography, then the
// tile's flips and quarter turns undone), the layer is sampled bilinearly,
// equalised by the plane's gain, and encoded through the inverse transfer
// function with an 8x8 ordered dither (present_common.glsl).

layout(local_size_x = 8, local_size_y = 8) in;

#ifndef OUTPUT_FORMAT
#define OUTPUT_FORMAT rgba8
#endif

layout(set = 0, binding = 1, OUTPUT_FORMAT) uniform writeonly image2D display;

#include "present_common.glsl"

void main() {
    ivec2 t = ivec2(gl_GlobalInvocationID.xy);
    if (t.x >= pc.size.x || t.y >= pc.size.y) {
        return;
    }
    ivec2 m = pc.origin + t;
    imageStore(display, m, present_pixel(t, m));
}
