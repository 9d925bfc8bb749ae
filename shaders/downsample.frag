#version 430 core
// Box filter: each output pixel is the mean of the u_factor x u_factor block of supersampled
// pixels under it (anti-aliasing by supersampling; alpha becomes fractional coverage).
uniform sampler2DArray u_source;
uniform int u_factor;
layout(location = 0) out vec4 o_color;

void main() {
    ivec2 base = ivec2(gl_FragCoord.xy) * u_factor;
    vec4 sum = vec4(0.0);
    for (int j = 0; j < u_factor; ++j)
        for (int i = 0; i < u_factor; ++i)
            sum += texelFetch(u_source, ivec3(base + ivec2(i, j), gl_Layer), 0);
    o_color = sum / float(u_factor * u_factor);
}
