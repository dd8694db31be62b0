#version 330 core
// Markers for objects without triangles (bare .mad tracks, dummies): a wire octahedron
// at the object's world origin, turned with the object, a fixed size on screen.
uniform sampler2D u_matrices;
uniform mat4 u_view_proj;
uniform float u_size;  // world units

in int in_object;
in vec3 in_offset;

void main() {
    vec3 c0 = texelFetch(u_matrices, ivec2(0, in_object), 0).xyz;
    vec3 c1 = texelFetch(u_matrices, ivec2(1, in_object), 0).xyz;
    vec3 c2 = texelFetch(u_matrices, ivec2(2, in_object), 0).xyz;
    vec3 origin = texelFetch(u_matrices, ivec2(3, in_object), 0).xyz;
    float l0 = length(c0), l1 = length(c1), l2 = length(c2);
    mat3 rot = mat3(l0 > 1e-12 ? c0 / l0 : vec3(1.0, 0.0, 0.0),
                    l1 > 1e-12 ? c1 / l1 : vec3(0.0, 1.0, 0.0),
                    l2 > 1e-12 ? c2 / l2 : vec3(0.0, 0.0, 1.0));
    gl_Position = u_view_proj * vec4(origin + rot * in_offset * u_size, 1.0);
}
