#pragma once
/**
 * \file context.hpp
 * \brief Headless OpenGL contexts: EGL device, EGL Mesa surfaceless and OSMesa behind one interface.
 *
 * A context is created once per process and per (backend, device) and reused by every renderer
 * of that process (contexts that are destroyed and re-created leak in several drivers). After a
 * fork() the child never touches the parent's contexts: acquire_context() notices the new pid and
 * creates fresh ones.
 */
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "orbit/gl_api.hpp"

namespace orbit {

/// Which headless GL implementation to use.
enum class Backend {
    Auto,         ///< EGL device, then EGL surfaceless, then OSMesa; first that works.
    EGLDevice,    ///< EGL_EXT_platform_device: enumerate devices, prefer hardware.
    EGLSurfaceless,  ///< EGL_MESA_platform_surfaceless (Mesa only).
    EGL,          ///< EGL device, then EGL surfaceless.
    OSMesa,       ///< Mesa's off-screen software renderer, loaded at run time.
};

/// Parse "auto", "egl", "egl-device", "egl-surfaceless", "osmesa" (throws ArgumentError).
Backend parse_backend(const std::string& name);
/// The canonical name of a backend.
std::string backend_name(Backend backend);

/// What a context actually is: reported so that a silent software fallback is visible.
struct ContextInfo {
    std::string backend;      ///< "egl-device", "egl-surfaceless" or "osmesa".
    std::string device;       ///< EGL device description (extensions, DRM node), or "".
    int device_index = -1;    ///< Index among the EGL devices, -1 when not applicable.
    bool hardware = false;    ///< False for llvmpipe / softpipe / swrast.
    std::string gl_vendor, gl_renderer, gl_version;
    int gl_major = 0, gl_minor = 0;
};

/// Options for creating a context.
struct ContextOptions {
    Backend backend = Backend::Auto;
    /// EGL device index (after CUDA_VISIBLE_DEVICES mapping when it is set); -1 = choose.
    int device = -1;
    /// Fail instead of using a software rasteriser.
    bool require_hardware = false;
};

/**
 * \brief A current-able GL context with its loaded function table.
 *
 * All GL work goes through a ContextLock, which makes the context current on the calling thread
 * and releases it afterwards, so renderers can be used from any one thread at a time.
 */
class GLContext {
public:
    virtual ~GLContext() = default;
    const ContextInfo& info() const { return info_; }
    const GL& gl() const { return gl_; }
    std::mutex& mutex() { return mutex_; }
    virtual void make_current() = 0;
    virtual void release_current() = 0;

protected:
    /// Load function pointers and fill GL strings; called by implementations once current.
    void finish_init(void* (*get_proc)(const char*));
    ContextInfo info_;
    GL gl_;
    std::mutex mutex_;
};

/// Holds the context's mutex and keeps the context current for the scope.
class ContextLock {
public:
    explicit ContextLock(GLContext& ctx) : ctx_(ctx), lock_(ctx.mutex()) { ctx_.make_current(); }
    ~ContextLock() { ctx_.release_current(); }
    ContextLock(const ContextLock&) = delete;
    ContextLock& operator=(const ContextLock&) = delete;

private:
    GLContext& ctx_;
    std::lock_guard<std::mutex> lock_;
};

/**
 * \brief The process-wide context for these options, created on first use.
 *
 * Throws RenderError naming every backend that was tried and its EGL/OSMesa error code.
 * When options.backend is Auto, the environment variable ORBITNET_GL_BACKEND (if set)
 * chooses the backend instead.
 */
std::shared_ptr<GLContext> acquire_context(const ContextOptions& options);

/// Human-readable list of EGL devices visible to this process (for diagnostics).
std::vector<std::string> list_egl_devices();

// Implementations (context_egl.cpp, context_osmesa.cpp).
std::shared_ptr<GLContext> create_egl_device_context(const ContextOptions& options);
std::shared_ptr<GLContext> create_egl_surfaceless_context(const ContextOptions& options);
std::shared_ptr<GLContext> create_osmesa_context(const ContextOptions& options);

}  // namespace orbit
