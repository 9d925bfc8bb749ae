#version 430 core
#extension GL_ARB_shader_viewport_layer_array : enable
#extension GL_AMD_vertex_shader_layer : enable
// One instance per view, each drawn into its own layer of a 2D array framebuffer, so a view's
// pixels never depend on where it sits in the batch. The view's parameters come from u_views (8 RGBA32F texels per slot):
//   0..3  view-projection matrix columns (camera at the view's elevation)
//   4     (cos azimuth, sin azimuth, ambient, diffuse)
//   5     (direction towards the light, world, xyz; specular)
//   6     (camera position, world, xyz; unused)
//   7     (object scale along its own x, y, z before the turn; unused)
// Views are drawn upside down (y negated, which is exact) so that reading the array back yields
// (view, row from the top, column, RGBA).

layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in vec4 a_color;
layout(location = 4) in uint a_material;
layout(location = 5) in uint a_slot;  // per instance; baseInstance selects the first slot

uniform samplerBuffer u_views;
uniform samplerBuffer u_materials;  // 2 texels per material: diffuse RGBA; (layer or -1, 0, 0, 0)

out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_color;
// What is constant over a triangle is fetched here, once a vertex, not once a fragment.
flat out vec4 v_diffuse;  // the material's diffuse colour
flat out float v_layer;   // its texture layer, or -1
flat out vec4 v_light;    // direction towards the light (world), specular
flat out vec3 v_camera;   // camera position (world)
flat out vec2 v_shade;    // ambient, diffuse

void main() {
    int slot = int(a_slot);
    int t = slot * 8;
    mat4 view_projection = mat4(texelFetch(u_views, t), texelFetch(u_views, t + 1),
                                texelFetch(u_views, t + 2), texelFetch(u_views, t + 3));
    vec4 turn = texelFetch(u_views, t + 4);
    float c = turn.x, s = turn.y;
    // Scale the object along its own axes (normals by the inverse), then turn it about +z by
    // its azimuth.
    vec3 scale = texelFetch(u_views, t + 7).xyz;
    vec3 q = a_position * scale;
    vec3 m = a_normal / scale;
    vec3 p = vec3(c * q.x - s * q.y, s * q.x + c * q.y, q.z);
    vec3 n = vec3(c * m.x - s * m.y, s * m.x + c * m.y, m.z);
    vec4 clip = view_projection * vec4(p, 1.0);

    clip.y = -clip.y;
    gl_Position = clip;
    gl_Layer = slot;

    v_world = p;
    v_normal = n;
    v_uv = a_uv;
    v_color = a_color;
    int material = int(a_material) * 2;
    v_diffuse = texelFetch(u_materials, material);
    v_layer = texelFetch(u_materials, material + 1).x;
    v_light = texelFetch(u_views, t + 5);
    v_camera = texelFetch(u_views, t + 6).xyz;
    v_shade = turn.zw;
}
