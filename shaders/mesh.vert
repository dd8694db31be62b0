#version 330 core
// Ship triangles, lit per vertex as fixed-function OpenGL lights them (the game's renderer):
// each vertex's colour is computed here, clamped to 0..1, and interpolated across the
// triangle (Gouraud); the fragment shader only modulates it with the texture and adds the
// specular colour (GL_SEPARATE_SPECULAR_COLOR). Material ambient times the ambient light,
// material diffuse times N.L for each light of the rig, a specular highlight per light; on
// top of that an ambient term on the diffuse colour (u_ambient_term), so a face no light
// reaches is dim, never black. Lights are directional, given in view space (towards the
// light). A two-sided material's back faces get their own colour, lit with the normal
// flipped (GL_LIGHT_MODEL_TWO_SIDE).
// The renderer compiles this once per kind of material and rig it draws, with two defines:
// TWO_SIDED (1: the back faces' colour too, in two more varyings; 0: one-sided materials,
// whose back faces are culled) and LIGHT_COUNT, the rig's number of lights (the loop over
// them then has a fixed count). On a software GL both matter: llvmpipe runs a loop of a
// uniform count with a mask check each time round and both sides of a uniform branch, and
// every varying costs every triangle's set-up.
// World matrices come from a float texture, one row per object:
// texels 0..3 = world matrix columns, 4..6 = normal matrix columns (inverse transpose).
#ifndef TWO_SIDED
#define TWO_SIDED 1
#endif
#ifndef LIGHT_COUNT
#define LIGHT_COUNT 4
#endif
const int MAX_LIGHTS = 4;
uniform sampler2D u_matrices;
uniform mat4 u_view;
uniform mat4 u_proj;
uniform float u_depth_bias;  // pulls the wireframe overlay towards the eye (clip-space z)

uniform vec4 u_ambient;
uniform vec4 u_diffuse;
uniform vec4 u_specular;
uniform float u_shininess;
uniform bool u_self_illum;
uniform vec3 u_light_ambient;
uniform float u_ambient_term;
uniform vec3 u_light_dir[MAX_LIGHTS];
uniform vec3 u_light_color[MAX_LIGHTS];
uniform float u_light_specular[MAX_LIGHTS];

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in int in_object;

out vec2 v_uv;
out vec3 v_lit;        // front face: ambient + diffuse, 0..1 (modulated by the texture)
out vec3 v_spec;       // front face: specular, 0..1 (added after the texture)
#if TWO_SIDED
out vec3 v_lit_back;   // back face
out vec3 v_spec_back;
#endif

void light(vec3 n, vec3 v, out vec3 lit, out vec3 spec) {
    vec3 diffuse = vec3(u_ambient_term);
    vec3 s = vec3(0.0);
    for (int i = 0; i < LIGHT_COUNT; ++i) {
        vec3 l = u_light_dir[i];
        float d = max(dot(n, l), 0.0);
        diffuse += d * u_light_color[i];
        if (d > 0.0 && u_light_specular[i] > 0.0) {
            vec3 h = normalize(l + v);
            s += u_light_specular[i] * pow(max(dot(n, h), 0.0), u_shininess) * u_light_color[i];
        }
    }
    lit = clamp(u_ambient.rgb * u_light_ambient + u_diffuse.rgb * diffuse, 0.0, 1.0);
    spec = clamp(u_specular.rgb * s, 0.0, 1.0);
}

void main() {
    mat4 world = mat4(texelFetch(u_matrices, ivec2(0, in_object), 0),
                      texelFetch(u_matrices, ivec2(1, in_object), 0),
                      texelFetch(u_matrices, ivec2(2, in_object), 0),
                      texelFetch(u_matrices, ivec2(3, in_object), 0));
    mat3 nmat = mat3(texelFetch(u_matrices, ivec2(4, in_object), 0).xyz,
                     texelFetch(u_matrices, ivec2(5, in_object), 0).xyz,
                     texelFetch(u_matrices, ivec2(6, in_object), 0).xyz);
    vec4 view_pos = u_view * (world * vec4(in_position, 1.0));
    v_uv = in_uv;
    gl_Position = u_proj * view_pos;
    gl_Position.z -= u_depth_bias * gl_Position.w;
    if (u_self_illum) {  // unlit: the fragment shader shows the texture or the diffuse colour
        v_lit = v_spec = vec3(0.0);
#if TWO_SIDED
        v_lit_back = v_spec_back = vec3(0.0);
#endif
        return;
    }
    vec3 normal = mat3(u_view) * (nmat * in_normal);
    float len = length(normal);
    vec3 n = len > 1e-12 ? normal / len : vec3(0.0, 0.0, 1.0);
    vec3 v = normalize(-view_pos.xyz);
    light(n, v, v_lit, v_spec);
#if TWO_SIDED
    light(-n, v, v_lit_back, v_spec_back);
#endif
}
