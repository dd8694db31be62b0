#version 330 core
// The colour lit per vertex (mesh.vert) times the texture, plus the specular colour.
// A self-illuminated material shows its texture (or its diffuse colour) unlit. A ghost
// (onion skin) draws the same surface tinted and translucent (u_ghost.a > 0).
// TWO_SIDED (as in mesh.vert): a two-sided material's back faces show their own colour.
#ifndef TWO_SIDED
#define TWO_SIDED 1
#endif
uniform vec4 u_diffuse;
uniform bool u_textured;
uniform bool u_self_illum;
uniform bool u_translucent;
uniform sampler2D u_texture;
uniform vec4 u_ghost;  // rgb: tint, a: opacity; a == 0: an ordinary surface

in vec2 v_uv;
in vec3 v_lit;
in vec3 v_spec;
#if TWO_SIDED
in vec3 v_lit_back;
in vec3 v_spec_back;
#endif

out vec4 f_color;

void main() {
    vec4 tex = u_textured ? texture(u_texture, v_uv) : vec4(1.0);
    float alpha = u_translucent ? tex.a : 1.0;
    vec3 color;
    if (u_self_illum) {
        color = u_textured ? tex.rgb : u_diffuse.rgb;
    } else {
#if TWO_SIDED
        bool back = !gl_FrontFacing;
        color = (back ? v_lit_back : v_lit) * tex.rgb + (back ? v_spec_back : v_spec);
#else
        color = v_lit * tex.rgb + v_spec;
#endif
    }
    color = clamp(color, 0.0, 1.0);
    if (u_ghost.a > 0.0) {
        f_color = vec4(mix(color, u_ghost.rgb, 0.6), u_ghost.a);
        return;
    }
    f_color = vec4(color, alpha);
}
