#version 330 core
// Fixed-function style lighting, as the game's OpenGL renderer did it: material ambient
// times the ambient light, material diffuse times N.L for a key and a fill light, a
// specular highlight from the key light, texture modulating the lit colour.
// Lights are directional, given in view space (towards the light).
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
uniform vec3 u_key_dir;
uniform vec3 u_key_color;
uniform vec3 u_fill_dir;
uniform vec3 u_fill_color;

in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;

out vec4 f_color;

void main() {
    vec4 tex = u_textured ? texture(u_texture, v_uv) : vec4(1.0);
    float alpha = u_translucent ? tex.a : 1.0;
    if (u_self_illum) {
        vec3 base = u_textured ? tex.rgb : u_diffuse.rgb;
        f_color = vec4(base, alpha);
        return;
    }
    float len = length(v_normal);
    vec3 n = len > 1e-12 ? v_normal / len : vec3(0.0, 0.0, 1.0);
    if (u_two_sided && !gl_FrontFacing) n = -n;
    float kd = max(dot(n, u_key_dir), 0.0);
    float fd = max(dot(n, u_fill_dir), 0.0);
    vec3 v = normalize(-v_pos);
    vec3 h = normalize(u_key_dir + v);
    float ks = kd > 0.0 ? pow(max(dot(n, h), 0.0), u_shininess) : 0.0;
    vec3 lit = u_ambient.rgb * u_light_ambient + u_diffuse.rgb * (kd * u_key_color + fd * u_fill_color);
    vec3 color = lit * tex.rgb + u_specular.rgb * ks * u_key_color;
    f_color = vec4(clamp(color, 0.0, 1.0), alpha);
}
