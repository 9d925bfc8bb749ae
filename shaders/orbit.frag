#version 430 core
// Diffuse colour x vertex colour x optional texture, lit by ambient + one directional light
// (Lambert plus a small Blinn-Phong highlight). Normals face the camera (two-sided surfaces:
// car meshes are rarely closed or consistently wound). Alpha is coverage: 1 here, averaged by
// the multisample resolve.

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_color;
flat in uint v_material;
flat in int v_slot;

uniform samplerBuffer u_views;
uniform samplerBuffer u_materials;   // 2 texels per material: diffuse RGBA; (layer or -1, 0, 0, 0)
uniform sampler2DArray u_textures;

layout(location = 0) out vec4 o_color;

void main() {
    int m = int(v_material) * 2;
    vec4 base = texelFetch(u_materials, m) * v_color;
    float layer = texelFetch(u_materials, m + 1).x;
    if (layer >= 0.0) base *= texture(u_textures, vec3(v_uv, layer));
    if (base.a < 0.05) discard;  // cut-out decals

    int t = v_slot * 8;
    vec4 turn = texelFetch(u_views, t + 4);
    vec4 light = texelFetch(u_views, t + 5);
    vec3 camera = texelFetch(u_views, t + 6).xyz;

    vec3 n = normalize(v_normal);
    vec3 to_camera = normalize(camera - v_world);
    if (dot(n, to_camera) < 0.0) n = -n;
    float lambert = max(dot(n, light.xyz), 0.0);
    vec3 half_vector = normalize(light.xyz + to_camera);
    float highlight = light.w * pow(max(dot(n, half_vector), 0.0), 32.0) * step(0.0, lambert);
    vec3 rgb = base.rgb * (turn.z + turn.w * lambert) + vec3(highlight);
    o_color = vec4(clamp(rgb, 0.0, 1.0), 1.0);
}
