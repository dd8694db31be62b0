#version 330 core
// World-space coloured lines: ground grid, axes gizmo.
uniform mat4 u_mvp;
in vec3 in_position;
in vec4 in_color;
out vec4 v_color;
void main() {
    v_color = in_color;
    gl_Position = u_mvp * vec4(in_position, 1.0);
}
