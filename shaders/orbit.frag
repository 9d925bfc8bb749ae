#version 430 core
// Diffuse colour x vertex colour x optional texture, lit by ambient + one directional light
// (Lambert plus a small Blinn-Phong highlight). Normals face the camera (two-sided surfaces:
// car meshes are rarely closed or consistently wound). Alpha is coverage: 1 here, averaged by
// the multisample resolve.

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_color;
flat in vec4 v_diffuse;
flat in float v_layer;
flat in vec4 v_light;
flat in vec3 v_camera;
flat in vec2 v_shade;

uniform sampler2DArray u_textures;

layout(location = 0) out vec4 o_color;

void main() {
    vec4 base = v_diffuse * v_color;
#ifndef ORBIT_UNTEXTURED  // defined for the passes whose meshes have no texture
    if (v_layer >= 0.0) base *= texture(u_textures, vec3(v_uv, v_layer));
#endif
    if (base.a < 0.05) discard;  // cut-out decals

    vec3 n = normalize(v_normal);
    vec3 to_camera = normalize(v_camera - v_world);
    if (dot(n, to_camera) < 0.0) n = -n;
    float lambert = max(dot(n, v_light.xyz), 0.0);
    vec3 half_vector = normalize(v_light.xyz + to_camera);
    float highlight = v_light.w * pow(max(dot(n, half_vector), 0.0), 32.0) * step(0.0, lambert);
    vec3 rgb = base.rgb * (v_shade.x + v_shade.y * lambert) + vec3(highlight);
    o_color = vec4(clamp(rgb, 0.0, 1.0), 1.0);
}
