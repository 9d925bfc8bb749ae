// EGL contexts: the device platform (EGL_EXT_platform_device) and Mesa's surfaceless platform.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <sstream>

#include "orbit/check.hpp"
#include "orbit/context.hpp"

#ifndef EGL_CUDA_DEVICE_NV
#define EGL_CUDA_DEVICE_NV 0x323A
#endif
#ifndef EGL_PLATFORM_SURFACELESS_MESA
#define EGL_PLATFORM_SURFACELESS_MESA 0x31DD
#endif

namespace orbit {
namespace {

const char* egl_error_name(EGLint code) {
    switch (code) {
        case EGL_SUCCESS: return "EGL_SUCCESS";
        case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
        case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
        case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
        case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
        case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
        case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
        case EGL_BAD_CURRENT_SURFACE: return "EGL_BAD_CURRENT_SURFACE";
        case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
        case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
        case EGL_BAD_NATIVE_PIXMAP: return "EGL_BAD_NATIVE_PIXMAP";
        case EGL_BAD_NATIVE_WINDOW: return "EGL_BAD_NATIVE_WINDOW";
        case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
        case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
        case EGL_CONTEXT_LOST: return "EGL_CONTEXT_LOST";
        default: return "unknown EGL error";
    }
}

std::string egl_error(const char* call) {
    const EGLint code = eglGetError();
    std::ostringstream os;
    os << call << " failed with " << egl_error_name(code) << " (0x" << std::hex << code << ")";
    return os.str();
}

template <typename F>
F egl_proc(const char* name) {
    return reinterpret_cast<F>(eglGetProcAddress(name));
}

bool has_extension(const char* list, const char* ext) {
    if (!list) return false;
    const size_t n = std::strlen(ext);
    for (const char* p = list; (p = std::strstr(p, ext)) != nullptr; p += n) {
        if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
    }
    return false;
}

void* get_proc(const char* name) { return reinterpret_cast<void*>(eglGetProcAddress(name)); }

class EGLContextImpl final : public GLContext {
public:
    EGLContextImpl(EGLDisplay display, const std::string& backend, const std::string& device,
                   int device_index)
        : display_(display) {
        info_.backend = backend;
        info_.device = device;
        info_.device_index = device_index;
        EGLint major = 0, minor = 0;
        ORBIT_CHECK(eglInitialize(display_, &major, &minor), egl_error("eglInitialize"));
        ORBIT_CHECK(eglBindAPI(EGL_OPENGL_API), egl_error("eglBindAPI(EGL_OPENGL_API)"));
        const char* exts = eglQueryString(display_, EGL_EXTENSIONS);
        ORBIT_CHECK(has_extension(exts, "EGL_KHR_surfaceless_context"),
                    "the EGL display lacks EGL_KHR_surfaceless_context");

        EGLConfig config = nullptr;
        const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE,
                                         EGL_PBUFFER_BIT, EGL_NONE};
        EGLint count = 0;
        if (!eglChooseConfig(display_, config_attribs, &config, 1, &count) || count < 1) {
            const EGLint any_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
            ORBIT_CHECK(eglChooseConfig(display_, any_attribs, &config, 1, &count) && count > 0,
                        egl_error("eglChooseConfig (no OpenGL-renderable config)"));
        }
        const EGLint ctx_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 3,
                                      EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                      EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
        context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, ctx_attribs);
        ORBIT_CHECK(context_ != EGL_NO_CONTEXT, egl_error("eglCreateContext (OpenGL 4.3 core)"));
        try {
            ContextLock current(*this);  // (the derived class is complete here: virtual calls are safe)
            finish_init(&get_proc);
        } catch (...) {
            eglDestroyContext(display_, context_);  // a too-old context is not kept
            throw;
        }
    }
    /// Only contexts that never reached the registry end here (one that require_hardware refused):
    /// the registry keeps the others for the life of the process. Each refused one used to leak
    /// its driver context (about 2 MiB on llvmpipe).
    ~EGLContextImpl() override {
        if (getpid() == pid_) eglDestroyContext(display_, context_);
    }

    void make_current() override {
        ORBIT_CHECK(eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_),
                    egl_error("eglMakeCurrent"));
    }
    void release_current() override {
        eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }

private:
    EGLDisplay display_;
    EGLContext context_ = EGL_NO_CONTEXT;
    pid_t pid_ = getpid();  ///< A forked child never destroys its parent's context.
};

struct DeviceEntry {
    EGLDeviceEXT device;
    std::string description;
    bool software;
    int cuda = -1;
};

std::vector<DeviceEntry> enumerate_devices() {
    const char* client_exts = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    ORBIT_CHECK(has_extension(client_exts, "EGL_EXT_device_enumeration") ||
                    has_extension(client_exts, "EGL_EXT_device_base"),
                "EGL lacks EGL_EXT_device_enumeration");
    auto query_devices = egl_proc<PFNEGLQUERYDEVICESEXTPROC>("eglQueryDevicesEXT");
    auto query_string = egl_proc<PFNEGLQUERYDEVICESTRINGEXTPROC>("eglQueryDeviceStringEXT");
    auto query_attrib = egl_proc<PFNEGLQUERYDEVICEATTRIBEXTPROC>("eglQueryDeviceAttribEXT");
    ORBIT_CHECK(query_devices && query_string, "eglQueryDevicesEXT is not available");
    EGLint n = 0;
    ORBIT_CHECK(query_devices(0, nullptr, &n), egl_error("eglQueryDevicesEXT"));
    std::vector<EGLDeviceEXT> devices(static_cast<size_t>(n));
    if (n > 0) ORBIT_CHECK(query_devices(n, devices.data(), &n), egl_error("eglQueryDevicesEXT"));
    std::vector<DeviceEntry> out;
    for (EGLint i = 0; i < n; ++i) {
        DeviceEntry e{devices[i], "", false, -1};
        const char* exts = query_string(devices[i], EGL_EXTENSIONS);
        e.software = has_extension(exts, "EGL_MESA_device_software");
        std::string desc = e.software ? "software" : "hardware";
        if (has_extension(exts, "EGL_EXT_device_drm")) {
            if (const char* node = query_string(devices[i], EGL_DRM_DEVICE_FILE_EXT)) {
                desc += std::string(" ") + node;
            }
        }
        if (query_attrib && has_extension(exts, "EGL_NV_device_cuda")) {
            EGLAttrib cuda = -1;
            if (query_attrib(devices[i], EGL_CUDA_DEVICE_NV, &cuda)) {
                e.cuda = static_cast<int>(cuda);
                desc += " cuda:" + std::to_string(e.cuda);
            }
        }
        e.description = desc;
        out.push_back(e);
    }
    return out;
}

/// CUDA_VISIBLE_DEVICES as a list of physical indices; empty when unset or not numeric.
std::vector<int> cuda_visible_devices() {
    std::vector<int> ids;
    const char* env = std::getenv("CUDA_VISIBLE_DEVICES");
    if (!env) return ids;
    std::stringstream ss(env);
    std::string item;
    while (std::getline(ss, item, ',')) {
        char* end = nullptr;
        const long v = std::strtol(item.c_str(), &end, 10);
        if (end == item.c_str()) return {};  // UUIDs or MIG names: no index mapping possible
        ids.push_back(static_cast<int>(v));
    }
    return ids;
}

}  // namespace

std::vector<std::string> list_egl_devices() {
    std::vector<std::string> out;
    for (const auto& d : enumerate_devices()) out.push_back(d.description);
    return out;
}

std::shared_ptr<GLContext> create_egl_device_context(const ContextOptions& options) {
    auto devices = enumerate_devices();
    ORBIT_CHECK(!devices.empty(), "EGL lists no devices");
    const auto visible = cuda_visible_devices();
    int chosen = -1;
    auto by_cuda = [&](int cuda) {
        for (size_t i = 0; i < devices.size(); ++i)
            if (devices[i].cuda == cuda) return static_cast<int>(i);
        return -1;
    };
    if (options.device >= 0) {
        if (!visible.empty()) {
            ORBIT_CHECK_ARG(options.device < static_cast<int>(visible.size()), "device ",
                            options.device, " is out of range: CUDA_VISIBLE_DEVICES lists ",
                            visible.size(), " device(s)");
            chosen = by_cuda(visible[static_cast<size_t>(options.device)]);
        }
        if (chosen < 0) {
            ORBIT_CHECK_ARG(options.device < static_cast<int>(devices.size()), "device ",
                            options.device, " is out of range: EGL lists ", devices.size(),
                            " device(s)");
            chosen = options.device;
        }
    } else {
        if (!visible.empty()) chosen = by_cuda(visible.front());
        for (size_t i = 0; chosen < 0 && i < devices.size(); ++i)
            if (!devices[i].software) chosen = static_cast<int>(i);
        if (chosen < 0) chosen = 0;
    }
    auto get_display = egl_proc<PFNEGLGETPLATFORMDISPLAYEXTPROC>("eglGetPlatformDisplayEXT");
    ORBIT_CHECK(get_display, "eglGetPlatformDisplayEXT is not available");
    EGLDisplay display = get_display(EGL_PLATFORM_DEVICE_EXT,
                                     devices[static_cast<size_t>(chosen)].device, nullptr);
    ORBIT_CHECK(display != EGL_NO_DISPLAY, egl_error("eglGetPlatformDisplayEXT(device)"));
    return std::make_shared<EGLContextImpl>(display, "egl-device",
                                            devices[static_cast<size_t>(chosen)].description,
                                            chosen);
}

std::shared_ptr<GLContext> create_egl_surfaceless_context(const ContextOptions&) {
    const char* client_exts = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    ORBIT_CHECK(has_extension(client_exts, "EGL_MESA_platform_surfaceless"),
                "EGL lacks EGL_MESA_platform_surfaceless");
    auto get_display = egl_proc<PFNEGLGETPLATFORMDISPLAYEXTPROC>("eglGetPlatformDisplayEXT");
    ORBIT_CHECK(get_display, "eglGetPlatformDisplayEXT is not available");
    EGLDisplay display = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    ORBIT_CHECK(display != EGL_NO_DISPLAY, egl_error("eglGetPlatformDisplayEXT(surfaceless)"));
    return std::make_shared<EGLContextImpl>(display, "egl-surfaceless", "", -1);
}

}  // namespace orbit
