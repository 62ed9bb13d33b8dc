#version 460
// Present pass, fragment form: one triangle per tile, scissored to it; the
// rasteriser hands out the tile's pixels (present_common.glsl does the rest).

#include "present_common.glsl"

layout(location = 0) out vec4 out_code;

void main() {
    ivec2 m = ivec2(gl_FragCoord.xy);
    out_code = present_pixel(m - pc.origin, m);
}
