// orbitnet._render: the thin pybind11 layer over the orbit_render library. Type conversion only
// (with the layout checks that a conversion needs); every value and range rule is the core's,
// and its ArgumentError arrives in Python as ValueError. The GIL is released while importing
// and rendering.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>

#include "orbit/check.hpp"
#include "orbit/mesh_files.hpp"
#include "orbit/mesh_transform.hpp"
#include "orbit/renderer.hpp"

namespace py = pybind11;
using namespace orbit;

namespace {

template <typename T>
using carray = py::array_t<T, py::array::c_style | py::array::forcecast>;

py::tuple mesh_result(uint32_t handle, const MeshData& mesh) {
    py::list warnings;
    for (const auto& w : mesh.warnings) warnings.append(w);
    return py::make_tuple(handle, warnings, mesh.triangle_count(), mesh.textures.size());
}

MeshData mesh_from_arrays(carray<float> vertices, carray<int64_t> faces, py::object colors,
                          py::object uvs, py::object texture, const std::string& name) {
    ORBIT_CHECK_ARG(vertices.ndim() == 2 && vertices.shape(1) == 3, "vertices must have shape (V, 3)");
    ORBIT_CHECK_ARG(faces.ndim() == 2 && faces.shape(1) == 3, "faces must have shape (F, 3)");
    const size_t nv = size_t(vertices.shape(0)), nf = size_t(faces.shape(0));
    ORBIT_CHECK_ARG(nv > 0 && nf > 0, "a mesh needs at least one vertex and one face");
    MeshData m;
    m.name = name;
    m.vertices.resize(nv);
    auto v = vertices.unchecked<2>();
    for (size_t i = 0; i < nv; ++i) {
        Vertex& x = m.vertices[i];
        std::memset(&x, 0, sizeof x);
        for (int k = 0; k < 3; ++k) x.position[k] = v(py::ssize_t(i), k);
        for (int k = 0; k < 4; ++k) x.color[k] = 255;
    }
    auto f = faces.unchecked<2>();
    m.indices.resize(nf * 3);
    for (size_t i = 0; i < nf; ++i)
        for (int k = 0; k < 3; ++k) {
            const int64_t idx = f(py::ssize_t(i), k);
            ORBIT_CHECK_ARG(idx >= 0 && size_t(idx) < nv, "faces refer to vertex ", idx, ", outside [0, ", nv, ")");
            m.indices[i * 3 + size_t(k)] = uint32_t(idx);
        }
    if (!colors.is_none()) {
        auto c = colors.cast<carray<uint8_t>>();
        ORBIT_CHECK_ARG(c.ndim() == 2 && size_t(c.shape(0)) == nv && c.shape(1) == 4, "colors must be uint8 (V, 4)");
        auto cu = c.unchecked<2>();
        for (size_t i = 0; i < nv; ++i)
            for (int k = 0; k < 4; ++k) m.vertices[i].color[k] = cu(py::ssize_t(i), k);
    }
    if (!uvs.is_none()) {
        auto t = uvs.cast<carray<float>>();
        ORBIT_CHECK_ARG(t.ndim() == 2 && size_t(t.shape(0)) == nv && t.shape(1) == 2, "uvs must have shape (V, 2)");
        auto tu = t.unchecked<2>();
        for (size_t i = 0; i < nv; ++i)
            for (int k = 0; k < 2; ++k) m.vertices[i].uv[k] = tu(py::ssize_t(i), k);
    }
    Material mat{"default", {1.f, 1.f, 1.f, 1.f}, -1};
    if (!texture.is_none()) {
        auto img = texture.cast<carray<uint8_t>>();
        ORBIT_CHECK_ARG(img.ndim() == 3 && img.shape(2) == 4 && img.shape(0) > 0 && img.shape(1) > 0,
                "texture must be uint8 (H, W, 4)");
        Texture t;
        t.height = int(img.shape(0));
        t.width = int(img.shape(1));
        t.source = name + ":texture";
        t.rgba.resize(size_t(t.width) * t.height * 4);
        const size_t row = size_t(t.width) * 4;
        for (int y = 0; y < t.height; ++y)  // numpy row 0 is the top; textures are stored bottom first
            std::memcpy(&t.rgba[size_t(y) * row], img.data(t.height - 1 - y, 0, 0), row);
        m.textures.push_back(std::move(t));
        mat.texture = 0;
    }
    m.materials.push_back(mat);
    generate_normals(m);
    return m;
}

std::vector<float> floats(carray<float> a) { return std::vector<float>(a.data(), a.data() + a.size()); }

/// A deformation from its five stretches (front_overhang, rear_overhang, wheelbase, roof, taper;
/// none for no stretch) and the mirror flag; the core checks the ranges.
MeshDeformation deformation(const std::vector<float>& stretch, bool mirror) {
    ORBIT_CHECK_ARG(stretch.empty() || stretch.size() == 5,
                    "deform needs 5 values (front_overhang, rear_overhang, wheelbase, roof, taper), got ", stretch.size());
    MeshDeformation d;
    if (!stretch.empty()) d = {stretch[0], stretch[1], stretch[2], stretch[3], stretch[4]};
    d.mirror = mirror;
    check_deformation(d);
    return d;
}

}  // namespace

PYBIND11_MODULE(_render, m) {
    m.doc() = "Headless batched orbit renderer (C++ core of orbitnet). Use orbitnet.render.";
    static py::exception<RenderError> render_error(m, "RenderError", PyExc_RuntimeError);
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const ArgumentError& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        } catch (const RenderError& e) {
            PyErr_SetString(render_error.ptr(), e.what());
        }
    });

    m.def("list_egl_devices", &list_egl_devices, "Descriptions of the EGL devices this process sees.");
    m.def("library_versions", [] {
        py::dict d;
        for (const auto& kv : library_versions()) d[py::str(kv.first)] = kv.second;
        return d;
    }, "Versions of assimp and OpenImageIO in use.");
    m.def("import_cache_settings", [] {
        const ImportCacheSettings s = import_cache_from_environment();
        return py::make_tuple(s.dir, s.max_bytes);
    }, "The import cache's folder ('' when off) and size limit from ORBITNET_CACHE_DIR and ORBITNET_CACHE_MAX_BYTES.");
    m.def("seed_for_object", &seed_for_object, py::arg("seed"), py::arg("index"),
          "The seed that lights a mesh rendered alone as object `index` of a batch is lit with `seed`.");
    m.def("mesh_suffixes", [] { return mesh_suffixes(); },
          "The suffixes of mesh files that folder searches pick (orbit::mesh_suffixes), lower case with the dot.");
    m.def("check_view_counts", &check_view_counts, py::arg("elevations"), py::arg("azimuths"),
          "Raise ValueError unless there is at least one elevation and one azimuth.");
    m.def("antialias_for_supersample", [](int s) { return antialias_name(antialias_for_supersample(s)); },
          py::arg("supersample"), "The anti-aliasing mode of a supersample factor (1 none, 2 ssaa2, 4 ssaa4).");
    m.def("default_antialias", [] { return antialias_name(RendererOptions{}.antialias); },
          "The anti-aliasing mode a Renderer uses when none is given.");
    m.def("simplification_available", &simplification_available,
          "Whether this build can simplify meshes to a triangle budget (meshoptimizer).");
    m.def("memory_limit", [] {
        const MemoryLimit l = memory_limit();
        return py::make_tuple(l.bytes, l.source);
    }, "(bytes, source): the most memory one render_orbits call may hold.");

    py::class_<Renderer>(m, "Renderer")
        .def(py::init([](int size, const std::optional<std::string>& antialias, int texture_size,
                         const std::string& backend, int device, bool require_hardware) {
                 RendererOptions o;
                 o.size = size;
                 if (antialias) o.antialias = parse_antialias(*antialias);
                 o.texture_size = texture_size;
                 o.context.backend = parse_backend(backend);
                 o.context.device = device;
                 o.context.require_hardware = require_hardware;
                 py::gil_scoped_release release;
                 return new Renderer(o);
             }),
             py::arg("size"), py::arg("antialias"), py::arg("texture_size"), py::arg("backend"),
             py::arg("device"), py::arg("require_hardware"))
        .def("load",
             [](Renderer& r, const std::string& path, const std::string& helper, bool isolate,
                const std::string& up, const std::string& forward, bool normalize, double timeout,
                size_t max_memory_mb, std::optional<long long> max_triangles, const std::string& cache_dir,
                unsigned long long cache_max_bytes, const std::vector<float>& deform, bool mirror) {
                 const MeshDeformation d = deformation(deform, mirror);  // before the (slow) import
                 ImportOptions io;
                 io.up = up;
                 io.forward = forward;
                 io.normalize = normalize;
                 io.timeout_s = timeout;
                 io.max_memory_mb = max_memory_mb;
                 io.isolate = isolate;
                 io.helper = helper;
                 io.max_triangles = max_triangles;
                 io.cache_dir = cache_dir;
                 io.cache_max_bytes = cache_max_bytes;
                 MeshData mesh;
                 uint32_t handle = 0;
                 {
                     py::gil_scoped_release release;
                     mesh = load_mesh(path, io);
                     deform_mesh(mesh, d, io.normalize);
                     handle = r.add_mesh(mesh);
                 }
                 return mesh_result(handle, mesh);
             },
             py::arg("path"), py::arg("helper"), py::arg("isolate"), py::arg("up"), py::arg("forward"),
             py::arg("normalize"), py::arg("timeout"), py::arg("max_memory_mb"), py::arg("max_triangles"),
             py::arg("cache_dir"), py::arg("cache_max_bytes"), py::arg("deform"), py::arg("mirror"))
        .def("add_mesh",
             [](Renderer& r, carray<float> vertices, carray<int64_t> faces, py::object colors, py::object uvs,
                py::object texture, const std::string& name, const std::string& up, const std::string& forward,
                bool normalize, const std::vector<float>& deform, bool mirror) {
                 const MeshDeformation d = deformation(deform, mirror);
                 MeshData mesh = mesh_from_arrays(vertices, faces, colors, uvs, texture, name);
                 uint32_t handle = 0;
                 {
                     py::gil_scoped_release release;
                     try {
                         ImportOptions io;
                         io.up = up;
                         io.forward = forward;
                         io.normalize = normalize;
                         prepare_mesh(mesh, io, name);
                         deform_mesh(mesh, d, normalize);
                     } catch (const RenderError& e) {
                         throw ArgumentError(e.what());  // arrays are arguments: ValueError
                     }
                     handle = r.add_mesh(mesh);
                 }
                 return mesh_result(handle, mesh);
             },
             py::arg("vertices"), py::arg("faces"), py::arg("colors"), py::arg("uvs"), py::arg("texture"),
             py::arg("name"), py::arg("up"), py::arg("forward"), py::arg("normalize"), py::arg("deform"),
             py::arg("mirror"))
        .def("unload", &Renderer::unload, py::arg("handle"))
        .def("has_mesh", &Renderer::has_mesh, py::arg("handle"))
        .def("memory_needed", &Renderer::memory_needed, py::arg("views"))
        .def("check_memory", &Renderer::check_memory, py::arg("meshes"), py::arg("elevations"),
             py::arg("azimuths"))
        .def("render_orbits",
             [](Renderer& r, const std::vector<uint32_t>& meshes, carray<float> elevations, carray<float> offsets,
                py::object starts, py::object scales, py::dict lighting, float distance, float fov,
                uint64_t seed, bool cull_backfaces, py::array out) {
                 OrbitRequest q;
                 q.meshes = meshes;
                 ORBIT_CHECK_ARG(elevations.ndim() == 1 || elevations.ndim() == 2, "elevations must be 1-D (E,) or 2-D (B, E)");
                 q.num_elevations = int(elevations.shape(elevations.ndim() - 1));
                 if (elevations.ndim() == 2)
                     ORBIT_CHECK_ARG(size_t(elevations.shape(0)) == meshes.size(), "2-D elevations must have one row per mesh");
                 q.elevations = floats(elevations);
                 ORBIT_CHECK_ARG(offsets.ndim() == 1, "azimuth offsets must be 1-D");
                 q.azimuth_offsets = floats(offsets);
                 if (!starts.is_none()) q.start_azimuths = floats(starts.cast<carray<float>>());
                 if (!scales.is_none()) q.scales = floats(scales.cast<carray<float>>());
                 for (auto item : lighting) {
                     const std::string key = py::str(item.first);
                     const float value = item.second.cast<float>();
                     if (key == "ambient") q.lighting.ambient = value;
                     else if (key == "diffuse") q.lighting.diffuse = value;
                     else if (key == "specular") q.lighting.specular = value;
                     else if (key == "azimuth") q.lighting.azimuth = value;
                     else if (key == "elevation") q.lighting.elevation = value;
                     else if (key == "jitter") q.lighting.jitter = value;
                     else throw ArgumentError("unknown lighting key '" + key +
                                              "' (ambient, diffuse, specular, azimuth, elevation, jitter)");
                 }
                 q.camera.distance = distance;
                 q.camera.fov = fov;
                 q.seed = seed;
                 q.cull_backfaces = cull_backfaces;
                 ORBIT_CHECK_ARG(out.dtype().is(py::dtype::of<uint8_t>()), "out must be a uint8 array");
                 ORBIT_CHECK_ARG(out.flags() & py::array::c_style, "out must be C-contiguous");
                 ORBIT_CHECK_ARG(out.writeable(), "out must be writeable");
                 auto* data = static_cast<uint8_t*>(out.mutable_data());
                 const size_t bytes = size_t(out.nbytes());
                 py::gil_scoped_release release;
                 r.render_orbits(q, data, bytes);
             },
             py::arg("meshes"), py::arg("elevations"), py::arg("offsets"), py::arg("starts"), py::arg("scales"), py::arg("lighting"),
             py::arg("distance"), py::arg("fov"), py::arg("seed"), py::arg("cull_backfaces"), py::arg("out"))
        .def("info",
             [](const Renderer& r) {
                 const ContextInfo& c = r.context_info();
                 py::dict d;
                 d["backend"] = c.backend;
                 d["device"] = c.device;
                 d["device_index"] = c.device_index;
                 d["hardware"] = c.hardware;
                 d["gl_vendor"] = c.gl_vendor;
                 d["gl_renderer"] = c.gl_renderer;
                 d["gl_version"] = c.gl_version;
                 d["size"] = r.size();
                 d["antialias"] = antialias_name(r.antialias());
                 d["supersample"] = supersample_factor(r.antialias());
                 d["samples"] = supersample_factor(r.antialias()) * supersample_factor(r.antialias()) *
                                multisample_count(r.antialias());
                 return d;
             })
        .def("stats", [](const Renderer& r) {
            const RendererStats s = r.stats();
            py::dict d;
            d["meshes"] = s.meshes;
            d["vertices"] = s.vertices;
            d["vertex_capacity"] = s.vertex_capacity;
            d["indices"] = s.indices;
            d["index_capacity"] = s.index_capacity;
            d["materials"] = s.materials;
            d["material_capacity"] = s.material_capacity;
            d["texture_layers"] = s.texture_layers;
            d["texture_layer_capacity"] = s.texture_layer_capacity;
            d["views_per_pass"] = s.views_per_pass;
            return d;
        });
}
