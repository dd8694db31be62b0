#version 330 core
// A full-screen triangle for the backdrop: a vertical gradient from u_top to u_bottom.
uniform bool u_flip;  // the frame is drawn upside down (GL row 0 = the image's top row)
out float v_t;        // 0 at the image's top, 1 at its bottom
void main() {
    vec2 p = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
    v_t = u_flip ? (p.y + 1.0) * 0.5 : (1.0 - p.y) * 0.5;
    gl_Position = vec4(p, 1.0, 1.0);
}
