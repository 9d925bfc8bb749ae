// Backend selection, the per-process context registry and GL function loading.
#include "orbit/context.hpp"

#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <map>
#include <tuple>

#include "orbit/check.hpp"

namespace orbit {

void GL::load(void* (*get_proc)(const char*)) {
#define ORBIT_GL_LOAD(ret, name, params)                                                     \
    name = reinterpret_cast<ret(APIENTRY*) params>(get_proc("gl" #name));                    \
    ORBIT_CHECK(name != nullptr, "OpenGL function gl" #name " is not available; the renderer " \
                                 "needs an OpenGL 4.3 core context");
    ORBIT_GL_FUNCTIONS(ORBIT_GL_LOAD)
#undef ORBIT_GL_LOAD
#define ORBIT_GL_LOAD_OPTIONAL(ret, name, params) \
    name = reinterpret_cast<ret(APIENTRY*) params>(get_proc("gl" #name));
    ORBIT_GL_OPTIONAL_FUNCTIONS(ORBIT_GL_LOAD_OPTIONAL)
#undef ORBIT_GL_LOAD_OPTIONAL
}

bool GL::has_extension(const char* name) const {
    GLint n = 0;
    GetIntegerv(GL_NUM_EXTENSIONS, &n);
    for (GLint i = 0; i < n; ++i) {
        const GLubyte* e = GetStringi(GL_EXTENSIONS, GLuint(i));
        if (e && std::strcmp(reinterpret_cast<const char*>(e), name) == 0) return true;
    }
    return false;
}

void GLContext::finish_init(void* (*get_proc)(const char*)) {
    // glGetString and glGetIntegerv first, so a too-old context is reported by version.
    auto get_string = reinterpret_cast<const GLubyte*(APIENTRY*)(GLenum)>(get_proc("glGetString"));
    auto get_int = reinterpret_cast<void(APIENTRY*)(GLenum, GLint*)>(get_proc("glGetIntegerv"));
    ORBIT_CHECK(get_string && get_int, info_.backend, ": glGetString is not available");
    auto str = [&](GLenum name) {
        const GLubyte* s = get_string(name);
        return s ? std::string(reinterpret_cast<const char*>(s)) : std::string("?");
    };
    info_.gl_vendor = str(GL_VENDOR);
    info_.gl_renderer = str(GL_RENDERER);
    info_.gl_version = str(GL_VERSION);
    get_int(GL_MAJOR_VERSION, &info_.gl_major);
    get_int(GL_MINOR_VERSION, &info_.gl_minor);
    ORBIT_CHECK(info_.gl_major > 4 || (info_.gl_major == 4 && info_.gl_minor >= 3), info_.backend,
                ": OpenGL 4.3 core is required, the context is ", info_.gl_version, " (",
                info_.gl_renderer, ")");
    const std::string r = info_.gl_renderer;
    info_.hardware = r.find("llvmpipe") == std::string::npos &&
                     r.find("softpipe") == std::string::npos &&
                     r.find("swrast") == std::string::npos && r.find("SwiftShader") == std::string::npos;
    gl_.load(get_proc);
    // glvnd hands out dispatch stubs for any name: trust optional entry points by version only.
    const int version = info_.gl_major * 10 + info_.gl_minor;
    if (version < 45) gl_.GetTextureSubImage = nullptr;
    if (version < 44) gl_.ClearTexSubImage = nullptr;
}

Backend parse_backend(const std::string& name) {
    if (name == "auto" || name.empty()) return Backend::Auto;
    if (name == "egl") return Backend::EGL;
    if (name == "egl-device") return Backend::EGLDevice;
    if (name == "egl-surfaceless") return Backend::EGLSurfaceless;
    if (name == "osmesa") return Backend::OSMesa;
    throw ArgumentError(detail::format(
        "backend must be one of 'auto', 'egl', 'egl-device', 'egl-surfaceless', 'osmesa', got '",
        name, "'"));
}

std::string backend_name(Backend backend) {
    switch (backend) {
        case Backend::Auto: return "auto";
        case Backend::EGL: return "egl";
        case Backend::EGLDevice: return "egl-device";
        case Backend::EGLSurfaceless: return "egl-surfaceless";
        case Backend::OSMesa: return "osmesa";
    }
    return "?";
}

namespace {

std::vector<Backend> candidates(Backend backend) {
    switch (backend) {
        case Backend::Auto: return {Backend::EGLDevice, Backend::EGLSurfaceless, Backend::OSMesa};
        case Backend::EGL: return {Backend::EGLDevice, Backend::EGLSurfaceless};
        default: return {backend};
    }
}

std::shared_ptr<GLContext> create(Backend backend, const ContextOptions& options) {
    switch (backend) {
        case Backend::EGLDevice: return create_egl_device_context(options);
        case Backend::EGLSurfaceless: return create_egl_surfaceless_context(options);
        case Backend::OSMesa: return create_osmesa_context(options);
        default: break;
    }
    throw ArgumentError("internal: cannot create backend " + backend_name(backend));
}

/// The GL library a backend lives in: EGL (device and surfaceless share Mesa's libEGL and its
/// llvmpipe screen) or OSMesa (its own copy of gallium).
enum Library { kEGL = 1, kOSMesa = 2 };
int library_of(Backend b) { return b == Backend::OSMesa ? kOSMesa : kEGL; }

struct Registry {
    std::mutex mutex;
    pid_t pid = 0;
    std::map<std::tuple<int, int, bool>, std::shared_ptr<GLContext>> contexts;
    int initialised = 0;  ///< Libraries this process has created contexts with.
    /// Libraries initialised before a fork() in an ancestor: unusable here (their driver threads
    /// did not survive the fork; llvmpipe and NVIDIA's driver then hang).
    int inherited = 0;
};

Registry& registry() {
    // Deliberately never destroyed: tearing down EGL/OSMesa contexts at exit crashes some drivers.
    static Registry* r = new Registry();
    return *r;
}

}  // namespace

std::shared_ptr<GLContext> acquire_context(const ContextOptions& requested) {
    ContextOptions options = requested;
    if (options.backend == Backend::Auto) {
        if (const char* env = std::getenv("ORBITNET_GL_BACKEND"); env && *env) {
            try {
                options.backend = parse_backend(env);
            } catch (const ArgumentError& e) {
                throw ArgumentError(std::string("environment variable ORBITNET_GL_BACKEND: ") + e.what());
            }
        }
    }
    Registry& reg = registry();
    std::lock_guard<std::mutex> lock(reg.mutex);
    if (reg.pid != getpid()) {
        // Forked child: the parent's contexts are unusable here. Forget them without touching
        // them (destroying would act on the parent's driver state).
        for (auto& kv : reg.contexts) new std::shared_ptr<GLContext>(std::move(kv.second));
        reg.contexts.clear();
        if (reg.pid != 0) reg.inherited |= reg.initialised;
        reg.initialised = 0;
        reg.pid = getpid();
    }
    const auto key = std::make_tuple(static_cast<int>(options.backend), options.device,
                                     options.require_hardware);
    if (auto it = reg.contexts.find(key); it != reg.contexts.end()) return it->second;

    std::string failures;
    for (Backend b : candidates(options.backend)) {
        if (reg.inherited & library_of(b)) {
            failures += "\n  " + backend_name(b) + ": the parent process initialised " +
                        (library_of(b) == kOSMesa ? "OSMesa" : "EGL") +
                        " before fork(); its driver threads do not survive a fork, so it cannot be "
                        "used in this process (create renderers only in the workers, or start them "
                        "with the 'spawn' or 'forkserver' method)";
            continue;
        }
        reg.initialised |= library_of(b);  // even a failed attempt may have started the driver
        try {
            auto ctx = create(b, options);
            ORBIT_CHECK(!options.require_hardware || ctx->info().hardware, backend_name(b),
                        ": hardware rendering was required but the context renders with ",
                        ctx->info().gl_renderer);
            reg.contexts[key] = ctx;
            return ctx;
        } catch (const ArgumentError&) {
            throw;
        } catch (const std::exception& e) {
            failures += std::string("\n  ") + backend_name(b) + ": " + e.what();
        }
    }
    throw RenderError("no OpenGL 4.3 context could be created with backend '" +
                      backend_name(options.backend) + "':" + failures);
}

}  // namespace orbit
