#version 330 core
// Ship triangles. World matrices come from a float texture, one row per object:
// texels 0..3 = world matrix columns, 4..6 = normal matrix columns (inverse transpose).
uniform sampler2D u_matrices;
uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_depth_bias;  // pulls the wireframe overlay towards the eye (clip-space z)

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in int in_object;

out vec3 v_pos;     // view space
out vec3 v_normal;  // view space
out vec2 v_uv;

void main() {
    mat4 world = mat4(texelFetch(u_matrices, ivec2(0, in_object), 0),
                      texelFetch(u_matrices, ivec2(1, in_object), 0),
                      texelFetch(u_matrices, ivec2(2, in_object), 0),
                      texelFetch(u_matrices, ivec2(3, in_object), 0));
    mat3 nmat = mat3(texelFetch(u_matrices, ivec2(4, in_object), 0).xyz,
                     texelFetch(u_matrices, ivec2(5, in_object), 0).xyz,
                     texelFetch(u_matrices, ivec2(6, in_object), 0).xyz);
    vec4 view_pos = u_view * (world * vec4(in_position, 1.0));
    v_pos = view_pos.xyz;
    v_normal = mat3(u_view) * (nmat * in_normal);
    v_uv = in_uv;
    gl_Position = u_proj * view_pos;
    gl_Position.z -= u_depth_bias * gl_Position.w;
}
