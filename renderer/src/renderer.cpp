// The GPU-resident mesh cache and the batched orbit renderer.
#include "orbit/renderer.hpp"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>

#include "orbit/check.hpp"
#include "orbit_shaders.hpp"  // generated from shaders/ at build time
#include "range_allocator.hpp"
#include "saturate.hpp"
#include "texture_resample.hpp"

namespace orbit {
namespace {

using detail::add_sat;
using detail::mul_sat;
using detail::RangeAllocator;

constexpr double kPi = 3.14159265358979323846;
constexpr int kTexelsPerView = 8;
constexpr int kTexelsPerMaterial = 2;

struct GpuMesh {
    size_t first_vertex, vertex_count;
    size_t first_index, index_count;
    size_t first_material, material_count;
    std::vector<size_t> layers;
};

struct DrawCommand {
    GLuint count, instance_count, first_index;
    GLint base_vertex;
    GLuint base_instance;
};

uint64_t splitmix64(uint64_t& state) {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
/// The lighting-jitter RNG state of object b (OrbitRequest::seed); the multiplier is odd.
constexpr uint64_t kJitterMultiplier = 0x100000001B3ull;
constexpr uint64_t kJitterMultiplierInverse = 0xCE965057AFF6957Bull;
static_assert(kJitterMultiplier * kJitterMultiplierInverse == 1, "the inverse modulo 2^64");
uint64_t jitter_state(uint64_t seed, size_t b) { return seed * kJitterMultiplier + b + 1; }

/// Uniform in [-1, 1), identical on every platform (no std distributions).
double uniform_pm1(uint64_t& state) {
    return static_cast<double>(splitmix64(state) >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

}  // namespace

uint64_t seed_for_object(uint64_t seed, size_t index) {
    return seed + uint64_t(index) * kJitterMultiplierInverse;  // jitter_state(this, 0) == jitter_state(seed, index)
}

struct Renderer::Impl {
    const GL& gl;
    pid_t pid;
    int size, supersample, samples, texture_size, texture_levels;  ///< samples: of a drawn pixel (msaa)
    int max_views_per_pass = 1, allocated_views = 0;
    size_t framebuffer_bytes_per_view = 0;  ///< Colour + depth drawn, plus the output layer.

    /// The orbit program without and with the texture lookup (a pass whose meshes have no
    /// texture skips it: on llvmpipe the lookup costs even where no fragment takes it).
    GLuint program[2] = {0, 0};
    GLuint vao = 0;
    GLuint vbo = 0, ibo = 0, slot_vbo = 0, indirect = 0;
    GLuint view_buf = 0, view_tex = 0, material_buf = 0, material_tex = 0, texture_array = 0;
    GLuint downsample = 0;  ///< Box filter (supersampling) or resolve (multisampling) program.

    RangeAllocator vertices, indices, materials, layers;
    std::map<uint32_t, GpuMesh> meshes;
    uint32_t next_handle = 1;

    explicit Impl(const GL& g) : gl(g), pid(getpid()) {}

    void check_gl(const char* what) const {
        const GLenum e = gl.GetError();
        ORBIT_CHECK(e == GL_NO_ERROR, "OpenGL error 0x", std::hex, e, std::dec, " during ", what);
    }

    /// Throws `failed` and the info log, deleting `object`, when its `status` (compile or link)
    /// is not set; `object` otherwise.
    template <typename GetIv, typename GetLog, typename Delete>
    GLuint built(GLuint object, GLenum status, GetIv get_iv, GetLog get_log, Delete del, const std::string& failed) {
        GLint ok = 0;
        get_iv(object, status, &ok);
        if (!ok) {
            char log[4096] = {0};
            get_log(object, sizeof log, nullptr, log);
            del(object);
            throw RenderError(failed + log);
        }
        return object;
    }

    GLuint compile(GLenum type, const char* src, const char* name) {
        GLuint s = gl.CreateShader(type);
        gl.ShaderSource(s, 1, &src, nullptr);
        gl.CompileShader(s);
        return built(s, GL_COMPILE_STATUS, gl.GetShaderiv, gl.GetShaderInfoLog, gl.DeleteShader,
                     std::string("shader ") + name + " failed to compile: ");
    }

    GLuint link(const char* vert, const char* frag, const char* name) {
        GLuint vs = compile(GL_VERTEX_SHADER, vert, name);
        GLuint fs = compile(GL_FRAGMENT_SHADER, frag, name);
        GLuint p = gl.CreateProgram();
        gl.AttachShader(p, vs);
        gl.AttachShader(p, fs);
        gl.LinkProgram(p);
        gl.DeleteShader(vs);
        gl.DeleteShader(fs);
        return built(p, GL_LINK_STATUS, gl.GetProgramiv, gl.GetProgramInfoLog, gl.DeleteProgram,
                     std::string("shader program ") + name + " failed to link: ");
    }

    void init_programs() {
        std::string untextured = shaders::orbit_frag;
        untextured.insert(untextured.find('\n') + 1, "#define ORBIT_UNTEXTURED\n");
        for (int textured = 0; textured < 2; ++textured) {
            const GLuint p = program[textured] =
                link(shaders::orbit_vert, textured ? shaders::orbit_frag : untextured.c_str(), "orbit");
            gl.UseProgram(p);
            gl.Uniform1i(gl.GetUniformLocation(p, "u_views"), 0);
            gl.Uniform1i(gl.GetUniformLocation(p, "u_materials"), 1);
            gl.Uniform1i(gl.GetUniformLocation(p, "u_textures"), 2);
        }
        if (supersample > 1) {
            downsample = link(shaders::downsample_vert, shaders::downsample_frag, "downsample");
            gl.UseProgram(downsample);
            gl.Uniform1i(gl.GetUniformLocation(downsample, "u_source"), 3);
            gl.Uniform1i(gl.GetUniformLocation(downsample, "u_factor"), supersample);
        } else if (samples > 1) {
            downsample = link(shaders::downsample_vert, shaders::resolve_frag, "resolve");
            gl.UseProgram(downsample);
            gl.Uniform1i(gl.GetUniformLocation(downsample, "u_source"), 3);
            gl.Uniform1i(gl.GetUniformLocation(downsample, "u_samples"), samples);
        }
    }

    void bind_vertex_layout() {
        gl.BindVertexArray(vao);
        gl.BindBuffer(GL_ARRAY_BUFFER, vbo);
        const auto off = [](size_t o) { return reinterpret_cast<const void*>(o); };
        gl.VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex), off(offsetof(Vertex, position)));
        gl.VertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex), off(offsetof(Vertex, normal)));
        gl.VertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex), off(offsetof(Vertex, uv)));
        gl.VertexAttribPointer(3, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(Vertex), off(offsetof(Vertex, color)));
        gl.VertexAttribIPointer(4, 1, GL_UNSIGNED_INT, sizeof(Vertex), off(offsetof(Vertex, material)));
        for (GLuint i = 0; i < 5; ++i) gl.EnableVertexAttribArray(i);
        gl.BindBuffer(GL_ARRAY_BUFFER, slot_vbo);
        gl.VertexAttribIPointer(5, 1, GL_UNSIGNED_INT, sizeof(uint32_t), off(0));
        gl.VertexAttribDivisor(5, 1);
        gl.EnableVertexAttribArray(5);
        gl.BindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
    }

    /// After allocating the storage of `fresh` (a buffer or texture that is to replace an old one):
    /// on failure (GL_OUT_OF_MEMORY) delete it and throw, so that the old one and every mesh in it
    /// stay as they were. Replacing anyway lost the resident meshes' data, and the capacity the
    /// allocators were then given did not exist.
    void check_storage(GLuint fresh, bool texture, const char* what) {
        const GLenum e = gl.GetError();
        if (e == GL_NO_ERROR) return;
        if (texture) gl.DeleteTextures(1, &fresh);
        else gl.DeleteBuffers(1, &fresh);
        throw RenderError(detail::format("OpenGL error 0x", std::hex, e, std::dec, " during ", what,
                                         "; the resident meshes are kept"));
    }

    /// Replace `buffer` by one of `new_bytes`, keeping the first `old_bytes`.
    void grow_buffer(GLuint& buffer, size_t old_bytes, size_t new_bytes) {
        GLuint fresh = 0;
        gl.GenBuffers(1, &fresh);
        gl.BindBuffer(GL_COPY_WRITE_BUFFER, fresh);
        gl.BufferData(GL_COPY_WRITE_BUFFER, GLsizeiptr(new_bytes), nullptr, GL_DYNAMIC_DRAW);
        check_storage(fresh, false, "buffer growth");
        if (buffer && old_bytes) {
            gl.BindBuffer(GL_COPY_READ_BUFFER, buffer);
            gl.CopyBufferSubData(GL_COPY_READ_BUFFER, GL_COPY_WRITE_BUFFER, 0, 0, GLsizeiptr(old_bytes));
        }
        if (buffer) gl.DeleteBuffers(1, &buffer);
        buffer = fresh;
        check_gl("buffer growth");
    }

    void ensure_vertices(size_t n) {
        if (vertices.fits(n)) return;
        const size_t old = vertices.capacity(), cap = vertices.capacity_for(n);
        grow_buffer(vbo, old * sizeof(Vertex), cap * sizeof(Vertex));
        vertices.grow(cap);
        bind_vertex_layout();
    }
    void ensure_indices(size_t n) {
        if (indices.fits(n)) return;
        const size_t old = indices.capacity(), cap = indices.capacity_for(n);
        gl.BindVertexArray(0);
        grow_buffer(ibo, old * sizeof(uint32_t), cap * sizeof(uint32_t));
        indices.grow(cap);
        bind_vertex_layout();
    }
    void ensure_materials(size_t n) {
        if (materials.fits(n)) return;
        const size_t old = materials.capacity(), cap = materials.capacity_for(n);
        const size_t bytes = kTexelsPerMaterial * 4 * sizeof(float);
        grow_buffer(material_buf, old * bytes, cap * bytes);
        materials.grow(cap);
        gl.ActiveTexture(GL_TEXTURE1);
        gl.BindTexture(GL_TEXTURE_BUFFER, material_tex);
        gl.TexBuffer(GL_TEXTURE_BUFFER, GL_RGBA32F, material_buf);
        check_gl("material table growth");
    }
    void ensure_layers(size_t n) {
        if (n == 0) return;
        // Layers are allocated one at a time, so free count is what matters, not contiguity.
        if (layers.capacity() - layers.used() >= n) return;
        const size_t old = layers.capacity();
        GLint max_layers = 0;
        gl.GetIntegerv(GL_MAX_ARRAY_TEXTURE_LAYERS, &max_layers);
        const size_t new_cap = std::min(layers.capacity_for(n), size_t(max_layers));
        ORBIT_CHECK(new_cap - layers.used() >= n, "too many textures resident: ", layers.used() + n,
                    " > GL_MAX_ARRAY_TEXTURE_LAYERS = ", max_layers,
                    "; unload() meshes that are no longer needed");
        GLuint fresh = 0;
        gl.GenTextures(1, &fresh);
        gl.ActiveTexture(GL_TEXTURE2);
        gl.BindTexture(GL_TEXTURE_2D_ARRAY, fresh);
        gl.TexStorage3D(GL_TEXTURE_2D_ARRAY, texture_levels, GL_RGBA8, texture_size, texture_size,
                        GLsizei(new_cap));
        check_storage(fresh, true, "texture array growth");
        gl.TexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
        gl.TexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
        gl.TexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_WRAP_S, GL_REPEAT);
        gl.TexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_WRAP_T, GL_REPEAT);
        if (texture_array && old) {
            for (int level = 0; level < texture_levels; ++level) {
                const int s = std::max(1, texture_size >> level);
                gl.CopyImageSubData(texture_array, GL_TEXTURE_2D_ARRAY, level, 0, 0, 0, fresh,
                                    GL_TEXTURE_2D_ARRAY, level, 0, 0, 0, s, s, GLsizei(old));
            }
        }
        if (texture_array) gl.DeleteTextures(1, &texture_array);
        texture_array = fresh;
        layers.grow(new_cap);
        check_gl("texture array growth");
    }

    /// Layered targets: every view is one layer of a 2D array texture (multisampled with msaa),
    /// drawn at the supersampled size; with anti-aliasing a second layered pass box-filters or
    /// resolves into the output array.
    struct Layers {
        GLuint fbo = 0, color = 0, depth = 0;
        int tile = 0, samples = 1;
        GLenum target() const { return samples > 1 ? GL_TEXTURE_2D_MULTISAMPLE_ARRAY : GL_TEXTURE_2D_ARRAY; }
    };
    Layers drawn, output;  // output.fbo == 0 without anti-aliasing (drawn is the output)
    bool resolves() const { return supersample > 1 || samples > 1; }
    GLuint dummy_vao = 0;

    void allocate_layers(Layers& l, int tile, int samples, int layers, bool with_depth) {
        if (l.color) gl.DeleteTextures(1, &l.color);
        if (l.depth) gl.DeleteTextures(1, &l.depth);
        if (!l.fbo) gl.GenFramebuffers(1, &l.fbo);
        l.tile = tile;
        l.samples = samples;
        const GLenum target = l.target();
        auto storage = [&](GLenum format) {
            if (samples > 1) gl.TexStorage3DMultisample(target, samples, format, tile, tile, layers, GL_TRUE);
            else gl.TexStorage3D(target, 1, format, tile, tile, layers);
        };
        gl.GenTextures(1, &l.color);
        gl.BindTexture(target, l.color);
        storage(GL_RGBA8);
        if (samples == 1) {  // multisample textures have no sampler state
            gl.TexParameteri(target, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
            gl.TexParameteri(target, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        }
        gl.BindFramebuffer(GL_FRAMEBUFFER, l.fbo);
        gl.FramebufferTexture(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, l.color, 0);
        if (with_depth) {
            gl.GenTextures(1, &l.depth);
            gl.BindTexture(target, l.depth);
            storage(GL_DEPTH_COMPONENT24);
            gl.FramebufferTexture(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, l.depth, 0);
        }
        check_gl("framebuffer allocation");  // GL_OUT_OF_MEMORY before it shows as incompleteness
        const GLenum status = gl.CheckFramebufferStatus(GL_FRAMEBUFFER);
        ORBIT_CHECK(status == GL_FRAMEBUFFER_COMPLETE, "layered framebuffer of ", layers, " x ", tile, "x",
                    tile, " is incomplete (status 0x", std::hex, status, ")");
    }

    /// Layers a pass over `views` views needs: a power of two, at most max_views_per_pass.
    int framebuffer_layers(size_t views) const {
        if (views == 0) return 0;
        int layers = 1;
        while (size_t(layers) < views && layers < max_views_per_pass) layers *= 2;
        return std::min(layers, max_views_per_pass);
    }

    /// Make room for `views` layers (framebuffer_layers(views)).
    /// A failed allocation (GL_OUT_OF_MEMORY) has already freed the old layers: it leaves none, so
    /// the next call allocates again, and no GL error behind. (It used to leave allocated_views at
    /// the old count over deleted textures, and the error flag set: every later render failed.)
    void ensure_framebuffer(int views) {
        if (views <= allocated_views) return;
        const int layers = framebuffer_layers(size_t(views));
        allocated_views = 0;
        try {
            allocate_layers(drawn, size * supersample, samples, layers, true);
            if (resolves()) allocate_layers(output, size, 1, layers, false);
        } catch (...) {
            while (gl.GetError() != GL_NO_ERROR) {
            }
            throw;
        }
        allocated_views = layers;
    }

    /// Clear layers [0, n) of a target (only those, when GL 4.4 allows).
    void clear_layers(const Layers& l, int n) {
        if (gl.ClearTexSubImage) {
            const float zero[4] = {0.f, 0.f, 0.f, 0.f};
            const float one = 1.f;
            gl.ClearTexSubImage(l.color, 0, 0, 0, 0, l.tile, l.tile, n, GL_RGBA, GL_FLOAT, zero);
            if (l.depth) gl.ClearTexSubImage(l.depth, 0, 0, 0, 0, l.tile, l.tile, n, GL_DEPTH_COMPONENT, GL_FLOAT, &one);
        } else {
            gl.BindFramebuffer(GL_FRAMEBUFFER, l.fbo);
            gl.ClearColor(0.f, 0.f, 0.f, 0.f);
            gl.ClearDepth(1.0);
            gl.Clear(GL_COLOR_BUFFER_BIT | (l.depth ? GL_DEPTH_BUFFER_BIT : 0));
        }
    }

    /// Read layers [0, n) of the output straight into `out` ((n, H, W, 4), rows top first).
    void read_layers(int n, uint8_t* out) {
        const Layers& l = output.fbo ? output : drawn;
        const size_t view_bytes = size_t(l.tile) * l.tile * 4;
        gl.PixelStorei(GL_PACK_ALIGNMENT, 1);
        if (gl.GetTextureSubImage) {
            gl.GetTextureSubImage(l.color, 0, 0, 0, 0, l.tile, l.tile, n, GL_RGBA, GL_UNSIGNED_BYTE,
                                  GLsizei(view_bytes * size_t(n)), out);
            return;
        }
        GLuint fbo = 0;  // GL 4.3: one glReadPixels a layer
        gl.GenFramebuffers(1, &fbo);
        gl.BindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
        for (int i = 0; i < n; ++i) {
            gl.FramebufferTextureLayer(GL_READ_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, l.color, 0, i);
            gl.ReadPixels(0, 0, l.tile, l.tile, GL_RGBA, GL_UNSIGNED_BYTE, out + size_t(i) * view_bytes);
        }
        gl.DeleteFramebuffers(1, &fbo);
    }

    void destroy() {
        const GLuint buffers[] = {vbo, ibo, slot_vbo, indirect, view_buf, material_buf};
        for (GLuint b : buffers)
            if (b) gl.DeleteBuffers(1, &b);
        const GLuint textures[] = {view_tex, material_tex, texture_array};
        for (GLuint t : textures)
            if (t) gl.DeleteTextures(1, &t);
        for (const Layers* l : {&drawn, &output}) {
            if (l->fbo) gl.DeleteFramebuffers(1, &l->fbo);
            if (l->color) gl.DeleteTextures(1, &l->color);
            if (l->depth) gl.DeleteTextures(1, &l->depth);
        }
        if (dummy_vao) gl.DeleteVertexArrays(1, &dummy_vao);
        if (downsample) gl.DeleteProgram(downsample);
        if (vao) gl.DeleteVertexArrays(1, &vao);
        for (GLuint p : program)
            if (p) gl.DeleteProgram(p);
    }
};

Renderer::Renderer(const RendererOptions& options) : options_(options) {
    check_options(options);
    context_ = acquire_context(options.context);
    ContextLock lock(*context_);
    const GL& gl = context_->gl();
    gl.GetError();  // clear errors left by the context's creation
    impl_ = std::make_unique<Impl>(gl);
    Impl& d = *impl_;
    d.size = options.size;
    d.supersample = supersample_factor(options.antialias);
    d.samples = multisample_count(options.antialias);
    d.texture_size = options.texture_size;
    d.texture_levels = 1;
    while ((options.texture_size >> d.texture_levels) > 0) ++d.texture_levels;
    ORBIT_CHECK(gl.has_extension("GL_ARB_shader_viewport_layer_array") ||
                    gl.has_extension("GL_AMD_vertex_shader_layer"),
                "the GL driver (", context_->info().gl_renderer, ") lacks GL_ARB_shader_viewport_layer_array, "
                "needed to draw each view into its own layer");

    GLint max_layers = 0, max_tex = 0;
    gl.GetIntegerv(GL_MAX_ARRAY_TEXTURE_LAYERS, &max_layers);
    gl.GetIntegerv(GL_MAX_TEXTURE_SIZE, &max_tex);
    const int render = d.size * d.supersample;
    ORBIT_CHECK_ARG(render <= max_tex, "size x supersample = ", render, " exceeds GL_MAX_TEXTURE_SIZE (",
                    max_tex, ")");
    if (d.samples > 1) {
        GLint color_samples = 0, depth_samples = 0;
        gl.GetIntegerv(GL_MAX_COLOR_TEXTURE_SAMPLES, &color_samples);
        gl.GetIntegerv(GL_MAX_DEPTH_TEXTURE_SAMPLES, &depth_samples);
        ORBIT_CHECK(std::min(color_samples, depth_samples) >= d.samples, "antialias ",
                    antialias_name(options.antialias), " needs ", d.samples, " samples a pixel; the GL driver (",
                    context_->info().gl_renderer, ") offers ", std::min(color_samples, depth_samples));
    }
    // Views per pass: bounded by the layer limit and by framebuffer memory (colour + depth,
    // 8 bytes a drawn sample, plus the output).
    const size_t budget = size_t(256) << 20;
    const size_t per_view = size_t(render) * render * 8 * size_t(d.samples) + size_t(d.size) * d.size * 4;
    d.framebuffer_bytes_per_view = per_view;
    d.max_views_per_pass = int(std::max<size_t>(1, std::min<size_t>(size_t(max_layers), budget / per_view)));

    try {
        d.init_programs();
        gl.GenVertexArrays(1, &d.vao);
        gl.GenVertexArrays(1, &d.dummy_vao);
        gl.GenBuffers(1, &d.slot_vbo);
        std::vector<uint32_t> slots(size_t(d.max_views_per_pass));
        for (size_t i = 0; i < slots.size(); ++i) slots[i] = uint32_t(i);
        gl.BindBuffer(GL_ARRAY_BUFFER, d.slot_vbo);
        gl.BufferData(GL_ARRAY_BUFFER, GLsizeiptr(slots.size() * sizeof(uint32_t)), slots.data(), GL_STATIC_DRAW);
        gl.GenBuffers(1, &d.indirect);
        gl.GenBuffers(1, &d.view_buf);
        gl.GenTextures(1, &d.view_tex);
        gl.GenTextures(1, &d.material_tex);
        d.ensure_vertices(4096);
        d.ensure_indices(12288);
        d.ensure_materials(64);
        d.ensure_layers(8);
        d.check_gl("renderer initialisation");
    } catch (...) {
        d.destroy();
        throw;
    }
}

Renderer::~Renderer() {
    // In a forked child the context belongs to the parent: leave its objects alone.
    if (!impl_ || impl_->pid != getpid()) return;
    try {
        ContextLock lock(*context_);
        impl_->destroy();
    } catch (...) {
    }
}

const ContextInfo& Renderer::context_info() const { return context_->info(); }

bool Renderer::has_mesh(uint32_t handle) const {
    std::lock_guard<std::mutex> lock(context_->mutex());
    return impl_->meshes.count(handle) != 0;
}

size_t Renderer::triangle_count(uint32_t handle) const {
    std::lock_guard<std::mutex> lock(context_->mutex());
    auto it = impl_->meshes.find(handle);
    ORBIT_CHECK_ARG(it != impl_->meshes.end(), "unknown mesh handle ", handle);
    return it->second.index_count / 3;
}

uint32_t Renderer::add_mesh(const MeshData& mesh) {
    ORBIT_CHECK_ARG(!mesh.vertices.empty() && !mesh.indices.empty() && mesh.indices.size() % 3 == 0,
                    mesh.name, ": a mesh needs vertices and a multiple of 3 indices");
    ORBIT_CHECK_ARG(!mesh.materials.empty(), mesh.name, ": a mesh needs at least one material");
    for (uint32_t i : mesh.indices)
        ORBIT_CHECK_ARG(i < mesh.vertices.size(), mesh.name, ": face index ", i, " out of range");
    for (const Vertex& v : mesh.vertices)
        ORBIT_CHECK_ARG(v.material < mesh.materials.size(), mesh.name, ": vertex material out of range");
    ORBIT_CHECK_ARG(mesh.vertices.size() < (size_t(1) << 31), mesh.name, ": too many vertices");

    // Texture layers and mipmaps are prepared before touching GL (the slow part).
    const int ts = options_.texture_size;
    std::vector<std::vector<std::vector<uint8_t>>> mips;
    for (const Texture& t : mesh.textures) {
        ORBIT_CHECK_ARG(t.width > 0 && t.height > 0 && t.rgba.size() == size_t(t.width) * t.height * 4,
                        mesh.name, ": texture ", t.source, " has inconsistent dimensions");
        mips.push_back(detail::mip_chain(t, ts));
    }

    ContextLock lock(*context_);
    Impl& d = *impl_;
    const GL& gl = context_->gl();
    d.ensure_vertices(mesh.vertices.size());
    d.ensure_indices(mesh.indices.size());
    d.ensure_materials(mesh.materials.size());
    d.ensure_layers(mesh.textures.size());
    GpuMesh g{};
    g.vertex_count = mesh.vertices.size();
    g.index_count = mesh.indices.size();
    g.material_count = mesh.materials.size();
    d.vertices.allocate(g.vertex_count, &g.first_vertex);
    d.indices.allocate(g.index_count, &g.first_index);
    d.materials.allocate(g.material_count, &g.first_material);
    for (size_t i = 0; i < mesh.textures.size(); ++i) {
        size_t layer = 0;
        d.layers.allocate(1, &layer);
        g.layers.push_back(layer);
    }

    gl.ActiveTexture(GL_TEXTURE2);
    gl.BindTexture(GL_TEXTURE_2D_ARRAY, d.texture_array);
    gl.PixelStorei(GL_UNPACK_ALIGNMENT, 1);
    for (size_t i = 0; i < mips.size(); ++i)
        for (size_t level = 0; level < mips[i].size(); ++level) {
            const int s = std::max(1, ts >> level);
            gl.TexSubImage3D(GL_TEXTURE_2D_ARRAY, GLint(level), 0, 0, GLint(g.layers[i]), s, s, 1,
                             GL_RGBA, GL_UNSIGNED_BYTE, mips[i][level].data());
        }

    std::vector<float> table(g.material_count * kTexelsPerMaterial * 4, 0.f);
    for (size_t m = 0; m < g.material_count; ++m) {
        const Material& mat = mesh.materials[m];
        std::copy(mat.diffuse.begin(), mat.diffuse.end(), &table[m * 8]);
        table[m * 8 + 4] = mat.texture >= 0 && size_t(mat.texture) < g.layers.size()
                               ? float(g.layers[size_t(mat.texture)]) : -1.f;
    }
    gl.BindBuffer(GL_TEXTURE_BUFFER, d.material_buf);
    gl.BufferSubData(GL_TEXTURE_BUFFER, GLintptr(g.first_material * 8 * sizeof(float)),
                     GLsizeiptr(table.size() * sizeof(float)), table.data());

    std::vector<Vertex> verts = mesh.vertices;
    for (Vertex& v : verts) v.material += uint32_t(g.first_material);
    gl.BindBuffer(GL_ARRAY_BUFFER, d.vbo);
    gl.BufferSubData(GL_ARRAY_BUFFER, GLintptr(g.first_vertex * sizeof(Vertex)),
                     GLsizeiptr(verts.size() * sizeof(Vertex)), verts.data());
    gl.BindVertexArray(d.vao);
    gl.BindBuffer(GL_ELEMENT_ARRAY_BUFFER, d.ibo);
    gl.BufferSubData(GL_ELEMENT_ARRAY_BUFFER, GLintptr(g.first_index * sizeof(uint32_t)),
                     GLsizeiptr(mesh.indices.size() * sizeof(uint32_t)), mesh.indices.data());
    d.check_gl("mesh upload");
    const uint32_t handle = d.next_handle++;
    d.meshes.emplace(handle, std::move(g));
    return handle;
}

void Renderer::unload(uint32_t handle) {
    std::lock_guard<std::mutex> lock(context_->mutex());
    Impl& d = *impl_;
    auto it = d.meshes.find(handle);
    ORBIT_CHECK_ARG(it != d.meshes.end(), "unknown mesh handle ", handle, " (already unloaded?)");
    const GpuMesh& g = it->second;
    d.vertices.release(g.first_vertex, g.vertex_count);
    d.indices.release(g.first_index, g.index_count);
    d.materials.release(g.first_material, g.material_count);
    for (size_t layer : g.layers) d.layers.release(layer, 1);
    d.meshes.erase(it);
}

RendererStats Renderer::stats() const {
    std::lock_guard<std::mutex> lock(context_->mutex());
    const Impl& d = *impl_;
    RendererStats s;
    s.meshes = d.meshes.size();
    s.vertices = d.vertices.used();
    s.vertex_capacity = d.vertices.capacity();
    s.indices = d.indices.used();
    s.index_capacity = d.indices.capacity();
    s.materials = d.materials.used();
    s.material_capacity = d.materials.capacity();
    s.texture_layers = d.layers.used();
    s.texture_layer_capacity = d.layers.capacity();
    s.views_per_pass = size_t(d.max_views_per_pass);
    return s;
}

size_t Renderer::output_size(const OrbitRequest& r) const {
    return r.meshes.size() * size_t(std::max(0, r.num_elevations)) * r.azimuth_offsets.size() *
           size_t(options_.size) * size_t(options_.size) * 4;
}

size_t Renderer::memory_needed(size_t views) const {
    const size_t view_bytes = size_t(options_.size) * size_t(options_.size) * 4;
    const size_t framebuffers = size_t(impl_->framebuffer_layers(views)) * impl_->framebuffer_bytes_per_view;
    return add_sat(mul_sat(views, view_bytes), framebuffers);
}

void Renderer::render_orbits(const OrbitRequest& r, uint8_t* out, size_t out_size) {
    ContextLock lock(*context_);
    Impl& d = *impl_;
    const size_t B = r.meshes.size(), K = r.azimuth_offsets.size();
    const int E = r.num_elevations;
    check_request(r);
    for (uint32_t m : r.meshes)
        ORBIT_CHECK_ARG(d.meshes.count(m), "unknown mesh handle ", m, " (unloaded, or from another renderer)");
    const Lighting& L = r.lighting;
    check_memory(B, size_t(E), K);  // the caller's buffer is judged as one render_orbits allocates
    const size_t need = output_size(r);
    ORBIT_CHECK_ARG(out_size == need, "output buffer holds ", out_size, " bytes, ", need, " needed");
    if (need == 0) return;

    // Per-object lighting, then per-view parameters (kTexelsPerView texels each).
    struct ObjectLight { glm::vec3 dir; float ambient, diffuse; };
    std::vector<ObjectLight> lights(B);
    for (size_t b = 0; b < B; ++b) {
        uint64_t state = jitter_state(r.seed, b);
        float az = L.azimuth, el = L.elevation, amb = L.ambient, dif = L.diffuse;
        if (L.jitter > 0.f) {
            az += float(L.jitter * 90.0 * uniform_pm1(state));
            el = std::clamp(el + float(L.jitter * 30.0 * uniform_pm1(state)), -90.f, 90.f);
            amb = std::max(0.f, amb + float(L.jitter * 0.15 * uniform_pm1(state)));
            dif = std::max(0.f, dif * float(1.0 + L.jitter * 0.3 * uniform_pm1(state)));
        }
        const double a = az * kPi / 180, e = el * kPi / 180;
        lights[b] = {glm::vec3(float(std::cos(e) * std::cos(a)), float(std::cos(e) * std::sin(a)), float(std::sin(e))),
                     amb, dif};
    }
    const float dist = r.camera.distance;
    const glm::mat4 projection = glm::perspective(float(r.camera.fov * kPi / 180), 1.f,
                                                  std::max(0.01f, dist - 1.05f), dist + 1.05f);
    const size_t views = B * size_t(E) * K;
    auto view_texels = [&](size_t v, float* t) {
        const size_t b = v / (size_t(E) * K), e = (v / K) % size_t(E), k = v % K;
        const float elev = r.elevations.size() == size_t(E) ? r.elevations[e] : r.elevations[b * E + e];
        const double el = elev * kPi / 180;
        const glm::vec3 eye(float(dist * std::cos(el)), 0.f, float(dist * std::sin(el)));
        const glm::vec3 up(float(-std::sin(el)), 0.f, float(std::cos(el)));
        const glm::mat4 vp = projection * glm::lookAt(eye, glm::vec3(0.f), up);
        std::memcpy(t, glm::value_ptr(vp), 16 * sizeof(float));
        const double az = ((r.start_azimuths.empty() ? 0.0 : double(r.start_azimuths[b])) +
                           double(r.azimuth_offsets[k])) * kPi / 180;
        const ObjectLight& ol = lights[b];
        const float* sc = r.scales.empty() ? nullptr : &r.scales[3 * b];
        const float rest[16] = {float(std::cos(az)), float(std::sin(az)), ol.ambient, ol.diffuse,
                                ol.dir.x, ol.dir.y, ol.dir.z, L.specular,
                                eye.x, eye.y, eye.z, 0.f,
                                sc ? sc[0] : 1.f, sc ? sc[1] : 1.f, sc ? sc[2] : 1.f, 0.f};
        std::memcpy(t + 16, rest, sizeof rest);
    };

    const GL& gl = context_->gl();
    const int per_pass = std::min<int>(d.max_views_per_pass, int(std::min<size_t>(views, size_t(1) << 30)));
    d.ensure_framebuffer(per_pass);
    gl.ActiveTexture(GL_TEXTURE0);
    gl.BindTexture(GL_TEXTURE_BUFFER, d.view_tex);
    gl.ActiveTexture(GL_TEXTURE1);
    gl.BindTexture(GL_TEXTURE_BUFFER, d.material_tex);
    gl.ActiveTexture(GL_TEXTURE2);
    gl.BindTexture(GL_TEXTURE_2D_ARRAY, d.texture_array);
    gl.DepthFunc(GL_LESS);

    const size_t views_per_mesh = size_t(E) * K;
    std::vector<float> texels;
    std::vector<DrawCommand> commands;
    const size_t view_bytes = size_t(d.size) * size_t(d.size) * 4;
    for (size_t first = 0; first < views; first += size_t(per_pass)) {
        const size_t n = std::min(views - first, size_t(per_pass));
        texels.resize(n * kTexelsPerView * 4);
        for (size_t i = 0; i < n; ++i) view_texels(first + i, &texels[i * kTexelsPerView * 4]);
        gl.BindBuffer(GL_TEXTURE_BUFFER, d.view_buf);
        gl.BufferData(GL_TEXTURE_BUFFER, GLsizeiptr(texels.size() * sizeof(float)), texels.data(), GL_STREAM_DRAW);
        gl.ActiveTexture(GL_TEXTURE0);
        gl.TexBuffer(GL_TEXTURE_BUFFER, GL_RGBA32F, d.view_buf);

        // One indirect command per mesh whose views fall in this pass.
        commands.clear();
        for (size_t b = first / views_per_mesh; b < B && b * views_per_mesh < first + n; ++b) {
            const size_t lo = std::max(first, b * views_per_mesh);
            const size_t hi = std::min(first + n, (b + 1) * views_per_mesh);
            const GpuMesh& g = d.meshes.at(r.meshes[b]);
            commands.push_back({GLuint(g.index_count), GLuint(hi - lo), GLuint(g.first_index),
                                GLint(g.first_vertex), GLuint(lo - first)});
        }
        gl.BindBuffer(GL_DRAW_INDIRECT_BUFFER, d.indirect);
        gl.BufferData(GL_DRAW_INDIRECT_BUFFER, GLsizeiptr(commands.size() * sizeof(DrawCommand)),
                      commands.data(), GL_STREAM_DRAW);

        d.clear_layers(d.drawn, int(n));
        const bool textured = std::any_of(r.meshes.begin() + long(first / views_per_mesh),
                                          r.meshes.begin() + long((first + n - 1) / views_per_mesh) + 1,
                                          [&](uint32_t m) { return !d.meshes.at(m).layers.empty(); });
        gl.UseProgram(d.program[textured ? 1 : 0]);
        gl.BindVertexArray(d.vao);
        gl.Enable(GL_DEPTH_TEST);
        if (r.cull_backfaces) {
            // Views are drawn upside down, which turns counter-clockwise (front) faces clockwise
            // on screen: culling GL_FRONT there drops the meshes' back faces.
            gl.Enable(GL_CULL_FACE);
            gl.CullFace(GL_FRONT);
        } else {
            gl.Disable(GL_CULL_FACE);
        }
        gl.BindFramebuffer(GL_FRAMEBUFFER, d.drawn.fbo);
        gl.Viewport(0, 0, d.drawn.tile, d.drawn.tile);
        gl.MultiDrawElementsIndirect(GL_TRIANGLES, GL_UNSIGNED_INT, nullptr, GLsizei(commands.size()), 0);
        if (d.resolves()) {
            // Box-filter or resolve every layer in one instanced draw (instance = layer).
            gl.Disable(GL_DEPTH_TEST);
            gl.Disable(GL_CULL_FACE);  // the full-screen triangle must cover every output pixel
            gl.UseProgram(d.downsample);
            gl.BindVertexArray(d.dummy_vao);
            gl.ActiveTexture(GL_TEXTURE3);
            gl.BindTexture(d.drawn.target(), d.drawn.color);
            gl.BindFramebuffer(GL_FRAMEBUFFER, d.output.fbo);
            gl.Viewport(0, 0, d.size, d.size);
            gl.DrawArraysInstanced(GL_TRIANGLES, 0, 3, GLsizei(n));
        }
        d.read_layers(int(n), out + first * view_bytes);
        d.check_gl("orbit rendering");
    }
    gl.BindFramebuffer(GL_FRAMEBUFFER, 0);
}

}  // namespace orbit
