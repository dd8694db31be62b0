#version 330 core
// Object pivots: a small tripod of the object's axes at its world origin
// (x red = up, y green = right, z blue = forward), a fixed size on screen.
uniform sampler2D u_matrices;
uniform mat4 u_view_proj;
uniform float u_size;  // world units

in int in_object;
in int in_axis;
in float in_end;

out vec4 v_color;

void main() {
    vec4 col = texelFetch(u_matrices, ivec2(in_axis, in_object), 0);
    vec3 origin = texelFetch(u_matrices, ivec2(3, in_object), 0).xyz;
    float len = length(col.xyz);
    vec3 axis = len > 1e-12 ? col.xyz / len : vec3(0.0);
    vec3 p = origin + axis * (u_size * in_end);
    vec3 rgb = in_axis == 0 ? vec3(1.0, 0.25, 0.2) : (in_axis == 1 ? vec3(0.3, 0.95, 0.3) : vec3(0.3, 0.55, 1.0));
    v_color = vec4(rgb, 1.0);
    gl_Position = u_view_proj * vec4(p, 1.0);
}
