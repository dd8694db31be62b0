#version 330 core
uniform vec4 u_top;
uniform vec4 u_bottom;
in float v_t;
out vec4 f_color;
void main() {
    f_color = mix(u_top, u_bottom, clamp(v_t, 0.0, 1.0));
}
