#version 460
#extension GL_EXT_multiview : require
#include "common.glsl"

// One matrix and colour per view: gl_ViewIndex picks them, so one draw fills all layers.
layout(set = 0, binding = 0) uniform Views {
    mat4 view_proj[MAX_VIEWS];
    vec4 color[MAX_VIEWS];
} views;

layout(location = 0) flat out vec4 v_color;

const vec2 POSITIONS[3] = vec2[](vec2(-1.0, 1.0), vec2(1.0, 1.0), vec2(0.0, -1.0));

void main() {
    gl_Position = views.view_proj[gl_ViewIndex] * vec4(POSITIONS[gl_VertexIndex], 0.0, 1.0);
    v_color = views.color[gl_ViewIndex];
}
