// Geometric augmentation of prepared meshes: smooth proportional deformations and mirroring.
#include "orbit/mesh_transform.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "orbit/check.hpp"

namespace orbit {

namespace {

constexpr double kLimit = 0.5;  // every stretch within [-kLimit, kLimit]

/// smoothstep from 0 at t = a to 1 at t = b, and its derivative.
double smooth(double a, double b, double t) {
    const double s = std::clamp((t - a) / (b - a), 0.0, 1.0);
    return s * s * (3 - 2 * s);
}
double smooth_slope(double a, double b, double t) {
    const double s = std::clamp((t - a) / (b - a), 0.0, 1.0);
    return 6 * s * (1 - s) / (b - a);
}
/// The integral of smooth(a, b, .) from below a to t (closed form).
double smooth_integral(double a, double b, double t) {
    if (t <= a) return 0;
    if (t >= b) return (b - a) / 2 + (t - b);
    const double s = (t - a) / (b - a);
    return (b - a) * (s * s * s - s * s * s * s / 2);
}

/// The map of one coordinate and its slope: x' = lo + extent * map(u), dx'/dx = slope(u).
struct Profile {
    double value, slope;
};

Profile lengthwise(const MeshDeformation& d, double u) {
    const double rear = 1 - smooth(0.06, 0.12, u), mid = smooth(0.32, 0.40, u) - smooth(0.60, 0.68, u);
    const double value = u + d.rear_overhang * (u - smooth_integral(0.06, 0.12, u)) +
                         d.wheelbase * (smooth_integral(0.32, 0.40, u) - smooth_integral(0.60, 0.68, u)) +
                         d.front_overhang * smooth_integral(0.88, 0.94, u);
    return {value, 1 + d.rear_overhang * rear + d.wheelbase * mid + d.front_overhang * smooth(0.88, 0.94, u)};
}

Profile upward(const MeshDeformation& d, double v) {
    return {v + d.roof * smooth_integral(0.5, 0.65, v), 1 + d.roof * smooth(0.5, 0.65, v)};
}

/// The width factor h(v) and dh/dv.
Profile widthwise(const MeshDeformation& d, double v) {
    return {1 - d.taper * smooth(0.45, 1.0, v), -d.taper * smooth_slope(0.45, 1.0, v)};
}

void normalise(float* n) {
    const double len = std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]);
    if (len > 0 && std::isfinite(len))
        for (int k = 0; k < 3; ++k) n[k] = static_cast<float>(n[k] / len);
}

void deform_vertices(MeshData& mesh, const MeshDeformation& d) {
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    for (uint32_t idx : mesh.indices)
        for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], double(mesh.vertices[idx].position[k]));
            hi[k] = std::max(hi[k], double(mesh.vertices[idx].position[k]));
        }
    // A flat mesh (no length or no height) is at u = 0 or v = 0 throughout.
    const double length = hi[0] - lo[0], height = hi[2] - lo[2];
    const double to_u = length > 0 ? 1 / length : 0, to_v = height > 0 ? 1 / height : 0;
    for (Vertex& vert : mesh.vertices) {
        float* p = vert.position;
        const double u = (p[0] - lo[0]) * to_u, v = (p[2] - lo[2]) * to_v;
        const Profile x = lengthwise(d, u), z = upward(d, v), w = widthwise(d, v);
        const double y = p[1];
        p[0] = static_cast<float>(lo[0] + length * x.value);
        p[1] = static_cast<float>(y * w.value);
        p[2] = static_cast<float>(lo[2] + height * z.value);
        // Normals by the inverse transpose of the Jacobian [[a, 0, 0], [0, b, c], [0, 0, e]].
        const double a = x.slope, b = w.value, c = y * w.slope * to_v, e = z.slope;
        float* n = vert.normal;
        const double ny = n[1];
        n[0] = static_cast<float>(n[0] / a);
        n[1] = static_cast<float>(ny / b);
        n[2] = static_cast<float>(n[2] / e - c * ny / (b * e));
        normalise(n);
    }
}

void mirror_vertices(MeshData& mesh) {
    for (Vertex& vert : mesh.vertices) {
        vert.position[1] = -vert.position[1];
        vert.normal[1] = -vert.normal[1];
    }
    for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) std::swap(mesh.indices[t + 1], mesh.indices[t + 2]);
}

}  // namespace

bool MeshDeformation::identity() const {
    return !mirror && front_overhang == 0 && rear_overhang == 0 && wheelbase == 0 && roof == 0 && taper == 0;
}

void check_deformation(const MeshDeformation& d) {
    const std::pair<const char*, float> values[] = {{"front_overhang", d.front_overhang},
                                                    {"rear_overhang", d.rear_overhang},
                                                    {"wheelbase", d.wheelbase},
                                                    {"roof", d.roof},
                                                    {"taper", d.taper}};
    for (const auto& [name, value] : values)
        ORBIT_CHECK_ARG(std::isfinite(value) && std::abs(value) <= kLimit, name, " must be within [-", kLimit,
                        ", ", kLimit, "], got ", value);
}

void deform_mesh(MeshData& mesh, const MeshDeformation& d, bool normalize) {
    check_deformation(d);
    const bool stretched = !MeshDeformation{d.front_overhang, d.rear_overhang, d.wheelbase, d.roof, d.taper}.identity();
    if (stretched) deform_vertices(mesh, d);
    if (d.mirror) mirror_vertices(mesh);
    if (stretched && normalize) {
        ImportOptions canonical;  // the mesh is already in the canonical frame
        canonical.up = "+z";
        canonical.forward = "+x";
        prepare_mesh(mesh, canonical, mesh.name);
    }
}

}  // namespace orbit
