#version 330 core
// A cheap post-process anti-aliasing pass for clips drawn without MSAA (the idea of FXAA,
// reduced to what a software GL affords): a pixel whose 4-neighbourhood shows a luma edge is
// blended with the neighbour across that edge, by how much it stands out from its
// neighbours. Five unfiltered fetches a pixel; flat areas return after the first five.
uniform sampler2D u_image;

out vec4 f_color;

float luma(vec3 c) {
    return dot(c, vec3(0.299, 0.587, 0.114));
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 last = textureSize(u_image, 0) - 1;
    vec3 c = texelFetch(u_image, p, 0).rgb;
    vec3 n = texelFetch(u_image, min(p + ivec2(0, 1), last), 0).rgb;
    vec3 s = texelFetch(u_image, max(p - ivec2(0, 1), ivec2(0)), 0).rgb;
    vec3 e = texelFetch(u_image, min(p + ivec2(1, 0), last), 0).rgb;
    vec3 w = texelFetch(u_image, max(p - ivec2(1, 0), ivec2(0)), 0).rgb;
    float lc = luma(c), ln = luma(n), ls = luma(s), le = luma(e), lw = luma(w);
    float lo = min(lc, min(min(ln, ls), min(le, lw)));
    float hi = max(lc, max(max(ln, ls), max(le, lw)));
    float range = hi - lo;
    if (range < max(1.0 / 12.0, hi * 0.25)) {
        f_color = vec4(c, 1.0);
        return;
    }
    // how much the pixel stands out from the average of its neighbours: 0 (on a ramp) .. 1 (a spike)
    float sub = clamp(abs(0.25 * (ln + ls + le + lw) - lc) / range, 0.0, 1.0);
    float amount = 0.5 * sub * sub * (3.0 - 2.0 * sub);
    // the edge runs where the gradient is smallest: blend across the steeper pair
    bool horizontal = abs(ln + ls - 2.0 * lc) >= abs(le + lw - 2.0 * lc);
    vec3 across;
    if (horizontal) {
        across = abs(ln - lc) >= abs(ls - lc) ? n : s;
    } else {
        across = abs(le - lc) >= abs(lw - lc) ? e : w;
    }
    f_color = vec4(mix(c, across, amount), 1.0);
}
