#version 330 core
// Fixed-function style lighting, as the game's OpenGL renderer did it: material ambient
// times the ambient light, material diffuse times N.L for each light of the rig, a
// specular highlight per light, texture modulating the lit colour. On top of that an
// ambient term on the diffuse colour (u_ambient_term), so a face no light reaches is dim,
// never black. Lights are directional, given in view space (towards the light).
// A ghost (onion skin) draws the same surface tinted and translucent (u_ghost.a > 0).
const int MAX_LIGHTS = 4;
uniform vec4 u_ambient;
uniform vec4 u_diffuse;
uniform vec4 u_specular;
uniform float u_shininess;
uniform bool u_textured;
uniform bool u_self_illum;
uniform bool u_two_sided;
uniform bool u_translucent;
uniform sampler2D u_texture;

uniform vec3 u_light_ambient;
uniform float u_ambient_term;
uniform int u_light_count;
uniform vec3 u_light_dir[MAX_LIGHTS];
uniform vec3 u_light_color[MAX_LIGHTS];
uniform float u_light_specular[MAX_LIGHTS];
uniform vec4 u_ghost;  // rgb: tint, a: opacity; a == 0: an ordinary surface

in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;

out vec4 f_color;

void main() {
    vec4 tex = u_textured ? texture(u_texture, v_uv) : vec4(1.0);
    float alpha = u_translucent ? tex.a : 1.0;
    vec3 color;
    if (u_self_illum) {
        color = u_textured ? tex.rgb : u_diffuse.rgb;
    } else {
        float len = length(v_normal);
        vec3 n = len > 1e-12 ? v_normal / len : vec3(0.0, 0.0, 1.0);
        if (u_two_sided && !gl_FrontFacing) n = -n;
        vec3 v = normalize(-v_pos);
        vec3 diffuse = vec3(u_ambient_term);
        vec3 spec = vec3(0.0);
        for (int i = 0; i < MAX_LIGHTS; ++i) {
            if (i >= u_light_count) break;
            vec3 l = u_light_dir[i];
            float d = max(dot(n, l), 0.0);
            diffuse += d * u_light_color[i];
            if (d > 0.0 && u_light_specular[i] > 0.0) {
                vec3 h = normalize(l + v);
                spec += u_light_specular[i] * pow(max(dot(n, h), 0.0), u_shininess) * u_light_color[i];
            }
        }
        vec3 lit = u_ambient.rgb * u_light_ambient + u_diffuse.rgb * diffuse;
        color = lit * tex.rgb + u_specular.rgb * spec;
    }
    color = clamp(color, 0.0, 1.0);
    if (u_ghost.a > 0.0) {
        f_color = vec4(mix(color, u_ghost.rgb, 0.6), u_ghost.a);
        return;
    }
    f_color = vec4(color, alpha);
}
