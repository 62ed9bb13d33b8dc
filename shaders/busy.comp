#version 460
// The `--gpu-load` busy pass (src/passes/load_pass.rs): one invocation runs
// a chain of dependent arithmetic for a set number of steps; the pass
// dispatches it as many times as the load needs, one after the other. Why
// not one long loop: llvmpipe ends a shader's loops after 65535 iterations
// in all (gallivm's guard against a hung shader), which capped a single
// long loop, nested loops and a spin on the device clock alike at well
// under a millisecond.

layout(local_size_x = 1) in;

layout(push_constant) uniform Steps {
    uint steps;
} busy;

// Written only if the chain lands on a value it never reaches: the store
// keeps the loop from being optimised away without making every dispatch
// write.
layout(std430, set = 0, binding = 0) buffer Sink {
    float value;
} sink;

void main() {
    float x = 0.5;
    for (uint i = 0u; i < busy.steps; i++) {
        // Each step needs the last: no closed form, no reordering.
        x = fract(x * 1.618034 + 0.137);
    }
    if (x == -1.0) {
        sink.value = x;
    }
}
