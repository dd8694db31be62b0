#version 330 core
// Vertex normals as short lines: each vertex twice, in_end 0 at the vertex, 1 at the tip.
uniform sampler2D u_matrices;
uniform mat4 u_view_proj;
uniform float u_length;  // world units
uniform vec4 u_color;

in vec3 in_position;
in vec3 in_normal;
in int in_object;
in float in_end;

out vec4 v_color;

void main() {
    mat4 world = mat4(texelFetch(u_matrices, ivec2(0, in_object), 0),
                      texelFetch(u_matrices, ivec2(1, in_object), 0),
                      texelFetch(u_matrices, ivec2(2, in_object), 0),
                      texelFetch(u_matrices, ivec2(3, in_object), 0));
    mat3 nmat = mat3(texelFetch(u_matrices, ivec2(4, in_object), 0).xyz,
                     texelFetch(u_matrices, ivec2(5, in_object), 0).xyz,
                     texelFetch(u_matrices, ivec2(6, in_object), 0).xyz);
    vec3 n = nmat * in_normal;
    float len = length(n);
    n = len > 1e-12 ? n / len : vec3(0.0);
    vec3 p = (world * vec4(in_position, 1.0)).xyz + n * (u_length * in_end);
    v_color = mix(u_color, vec4(u_color.rgb * 0.5, u_color.a), in_end);
    gl_Position = u_view_proj * vec4(p, 1.0);
}
