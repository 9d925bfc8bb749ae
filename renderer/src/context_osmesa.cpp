// OSMesa fallback, loaded with dlopen so that builds and machines without it still work
// (newest Mesa releases removed OSMesa).
#include <dlfcn.h>
#include <unistd.h>

#include <vector>

#include "orbit/check.hpp"
#include "orbit/context.hpp"

#ifdef ORBIT_WITH_OSMESA
#include <GL/osmesa.h>
#endif

namespace orbit {

#ifdef ORBIT_WITH_OSMESA
namespace {

using CreateAttribsFn = OSMesaContext (*)(const int*, OSMesaContext);
using MakeCurrentFn = GLboolean (*)(OSMesaContext, void*, GLenum, GLsizei, GLsizei);
using GetProcFn = OSMESAproc (*)(const char*);
using DestroyFn = void (*)(OSMesaContext);

struct OSMesaLib {
    void* handle = nullptr;
    CreateAttribsFn create = nullptr;
    MakeCurrentFn make_current = nullptr;
    GetProcFn get_proc = nullptr;
    DestroyFn destroy = nullptr;
};

OSMesaLib& osmesa() {
    static OSMesaLib lib = [] {
        OSMesaLib l;
        for (const char* name : {"libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"}) {
            l.handle = dlopen(name, RTLD_NOW | RTLD_LOCAL);
            if (l.handle) break;
        }
        if (l.handle) {
            l.create = reinterpret_cast<CreateAttribsFn>(dlsym(l.handle, "OSMesaCreateContextAttribs"));
            l.make_current = reinterpret_cast<MakeCurrentFn>(dlsym(l.handle, "OSMesaMakeCurrent"));
            l.get_proc = reinterpret_cast<GetProcFn>(dlsym(l.handle, "OSMesaGetProcAddress"));
            l.destroy = reinterpret_cast<DestroyFn>(dlsym(l.handle, "OSMesaDestroyContext"));
        }
        return l;
    }();
    return lib;
}

void* get_proc(const char* name) { return reinterpret_cast<void*>(osmesa().get_proc(name)); }

class OSMesaContextImpl final : public GLContext {
public:
    OSMesaContextImpl() : buffer_(4 * 4 * 4) {
        OSMesaLib& lib = osmesa();
        ORBIT_CHECK(lib.handle, "libOSMesa could not be loaded (", dlerror(), ")");
        ORBIT_CHECK(lib.create && lib.make_current && lib.get_proc,
                    "libOSMesa lacks OSMesaCreateContextAttribs (OSMesa 11.2 or newer is needed)");
        const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 0,
                               OSMESA_PROFILE, OSMESA_CORE_PROFILE,
                               OSMESA_CONTEXT_MAJOR_VERSION, 4, OSMESA_CONTEXT_MINOR_VERSION, 3,
                               0};
        context_ = lib.create(attribs, nullptr);
        ORBIT_CHECK(context_, "OSMesaCreateContextAttribs failed for an OpenGL 4.3 core context");
        info_.backend = "osmesa";
        try {
            ContextLock current(*this);  // (the derived class is complete here: virtual calls are safe)
            finish_init(&get_proc);
        } catch (...) {
            if (lib.destroy) lib.destroy(context_);  // a too-old context is not kept
            throw;
        }
    }
    /// Only contexts that never reached the registry end here (see EGLContextImpl).
    ~OSMesaContextImpl() override {
        if (getpid() == pid_ && osmesa().destroy) osmesa().destroy(context_);
    }
    void make_current() override {
        // OSMesa needs a colour buffer; all rendering goes to framebuffer objects.
        ORBIT_CHECK(osmesa().make_current(context_, buffer_.data(), GL_UNSIGNED_BYTE, 4, 4),
                    "OSMesaMakeCurrent failed");
    }
    void release_current() override { osmesa().make_current(nullptr, nullptr, 0, 0, 0); }

private:
    OSMesaContext context_ = nullptr;
    std::vector<unsigned char> buffer_;
    pid_t pid_ = getpid();  ///< A forked child never destroys its parent's context.
};

}  // namespace

std::shared_ptr<GLContext> create_osmesa_context(const ContextOptions&) {
    return std::make_shared<OSMesaContextImpl>();
}

#else

std::shared_ptr<GLContext> create_osmesa_context(const ContextOptions&) {
    throw RenderError("this build has no OSMesa backend (configure with -DORBIT_WITH_OSMESA=ON)");
}

#endif

}  // namespace orbit
