#version 460
// Pupil reference: one batch of viewpoints (the layers of one multiview
// pass) added into the f32 sum; the state's first batch starts the sum, its
// last multiplies by 1/K (src/passes/pupil_pass.rs).

layout(local_size_x = 8, local_size_y = 8) in;

layout(set = 0, binding = 0, rgba32f) uniform readonly image2DArray views;
layout(set = 0, binding = 1, rgba32f) uniform image2D sum;

layout(push_constant) uniform Push {
    uvec2 size;
    uint count;   // layers of this batch
    uint first;   // 1: the state's first batch (the sum starts at zero)
    float scale;  // 1/K on the state's last batch, else 1
} pc;

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.size.x || p.y >= pc.size.y) {
        return;
    }
    vec4 s = pc.first != 0u ? vec4(0.0) : imageLoad(sum, ivec2(p));
    for (uint l = 0u; l < pc.count; l++) {
        s += imageLoad(views, ivec3(p, l));
    }
    imageStore(sum, ivec2(p), s * pc.scale);
}
