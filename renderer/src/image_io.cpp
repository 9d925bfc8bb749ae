// Image decoding and encoding: the built-in codecs first (image_builtin.cpp: stb_image and an SGI
// reader, in every build), OpenImageIO only for what they cannot read or write, loaded with
// dlopen from liborbit_oiio.so on first need (builds with ORBIT_WITH_OIIO). A file the built-in
// codecs read therefore decodes to the same pixels in every build, and no binary links
// OpenImageIO's ~260 shared libraries.
#include <dlfcn.h>
#include <limits.h>
#include <stdlib.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>

#include "image_builtin.hpp"
#include "image_oiio_plugin.hpp"
#include "orbit/check.hpp"
#include "orbit/mesh.hpp"

namespace orbit {
namespace detail {
namespace {

/// OpenImageIO through liborbit_oiio.so, or why it is not available.
struct OiioPlugin {
    orbit_oiio_read_fn read = nullptr;
    orbit_oiio_free_fn free = nullptr;
    orbit_oiio_write_fn write = nullptr;
    orbit_oiio_version_fn version = nullptr;
    std::string unavailable;  ///< Why not, when `read` is null.
};

/// The folder of the binary this code is linked into (the Python module or an executable).
std::string own_folder() {
    static const int anchor = 0;
    Dl_info info{};
    std::string file;
    if (dladdr(&anchor, &info) && info.dli_fname && std::string(info.dli_fname).find(".so") != std::string::npos)
        file = info.dli_fname;
    else
        file = "/proc/self/exe";
    char resolved[PATH_MAX];
    if (!realpath(file.c_str(), resolved)) return ".";
    std::string f = resolved;
    const auto slash = f.find_last_of('/');
    return slash == std::string::npos ? "." : f.substr(0, slash);
}

OiioPlugin load_plugin() {
    OiioPlugin p;
#ifndef ORBIT_WITH_OIIO
    if (!std::getenv("ORBITNET_OIIO_PLUGIN")) {
        p.unavailable = "this build has no OpenImageIO (ORBIT_WITH_OIIO=OFF)";
        return p;
    }
#endif
    std::vector<std::string> candidates;
    if (const char* env = std::getenv("ORBITNET_OIIO_PLUGIN")) {
        if (!*env) {
            p.unavailable = "OpenImageIO is switched off (ORBITNET_OIIO_PLUGIN is empty)";
            return p;
        }
        candidates.push_back(env);
    } else {
        const std::string dir = own_folder();
        candidates = {dir + "/liborbit_oiio.so", dir + "/bin/liborbit_oiio.so"};
    }
    std::string errors;
    for (const std::string& c : candidates) {
        void* h = dlopen(c.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (!h) {
            errors += std::string(errors.empty() ? "" : "; ") + dlerror();
            continue;
        }
        auto abi = reinterpret_cast<orbit_oiio_abi_fn>(dlsym(h, "orbit_oiio_abi"));
        if (!abi || abi() != ORBIT_OIIO_ABI) {
            errors += (errors.empty() ? "" : "; ") + c + " is of another orbitnet version";
            dlclose(h);
            continue;
        }
        p.read = reinterpret_cast<orbit_oiio_read_fn>(dlsym(h, "orbit_oiio_read"));
        p.free = reinterpret_cast<orbit_oiio_free_fn>(dlsym(h, "orbit_oiio_free"));
        p.write = reinterpret_cast<orbit_oiio_write_fn>(dlsym(h, "orbit_oiio_write"));
        p.version = reinterpret_cast<orbit_oiio_version_fn>(dlsym(h, "orbit_oiio_version"));
        if (p.read && p.free && p.write && p.version) return p;  // kept loaded for the process
        p = OiioPlugin{};
        errors += (errors.empty() ? "" : "; ") + c + " lacks the orbit_oiio functions";
        dlclose(h);
    }
    p.unavailable = "OpenImageIO's plugin could not be loaded (" + errors + ")";
    return p;
}

const OiioPlugin& oiio() {
    static const OiioPlugin plugin = load_plugin();  // once per process, thread-safe
    return plugin;
}

Texture to_texture(const Pixels& px, const std::string& label) {
    const int w = px.width, h = px.height, nc = px.channels;
    Texture t;
    t.width = w;
    t.height = h;
    t.source = label;
    t.rgba.resize(size_t(w) * h * 4);
    for (int y = 0; y < h; ++y) {
        const uint8_t* src = &px.data[size_t(h - 1 - y) * w * nc];  // flip: bottom row first
        uint8_t* dst = &t.rgba[size_t(y) * w * 4];
        for (int x = 0; x < w; ++x, src += nc, dst += 4) {
            if (nc >= 3) {
                dst[0] = src[0], dst[1] = src[1], dst[2] = src[2];
                dst[3] = nc >= 4 ? src[3] : 255;
            } else {
                dst[0] = dst[1] = dst[2] = src[0];
                dst[3] = nc == 2 ? src[1] : 255;
            }
        }
    }
    return t;
}

std::vector<uint8_t> read_file(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    ORBIT_CHECK(f, path, ": cannot read image: cannot open the file");
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    ORBIT_CHECK(!f.bad(), path, ": cannot read image: read error");
    return bytes;
}

/// Decode with the built-in codecs, else OpenImageIO (when loadable): `path` names the file
/// (read from disk by OpenImageIO when `data` is null) or the format of `data`.
Texture decode(const std::string& path, const uint8_t* data, size_t size, const std::string& label) {
    Pixels px;
    std::string why;
    if (data && decode_builtin(data, size, &px, &why)) return to_texture(px, label);
    const OiioPlugin& p = oiio();
    ORBIT_CHECK(p.read, label, ": cannot read image: ", why, "; ", p.unavailable);
    char err[1024] = {0};
    uint8_t* pixels = nullptr;
    ORBIT_CHECK(p.read(path.c_str(), data, size, &px.width, &px.height, &px.channels, &pixels, err, sizeof err) == 0,
                label, ": ", err, " (built-in decoders: ", why, ")");
    px.data.assign(pixels, pixels + size_t(px.width) * px.height * px.channels);
    p.free(pixels);
    return to_texture(px, label);
}

}  // namespace

Texture read_texture_oiio(const std::string& path) {
    const OiioPlugin& p = oiio();
    ORBIT_CHECK(p.read, path, ": ", p.unavailable);
    Pixels px;
    char err[1024] = {0};
    uint8_t* pixels = nullptr;
    ORBIT_CHECK(p.read(path.c_str(), nullptr, 0, &px.width, &px.height, &px.channels, &pixels, err, sizeof err) == 0,
                path, ": ", err);
    px.data.assign(pixels, pixels + size_t(px.width) * px.height * px.channels);
    p.free(pixels);
    return to_texture(px, path);
}

bool oiio_available(std::string* why) {
    if (!oiio().read && why) *why = oiio().unavailable;
    return oiio().read != nullptr;
}

std::string simplifier_version();  // simplify.cpp

}  // namespace detail

std::string assimp_version();  // import_assimp.cpp

std::vector<std::pair<std::string, std::string>> library_versions() {
    // Compile-time versions: asking the plugin would load OpenImageIO on every cached load.
    std::vector<std::pair<std::string, std::string>> v = {{"assimp", assimp_version()},
                                                         {"image codecs", detail::builtin_codec_version()}};
#ifdef ORBIT_OIIO_VERSION
    v.emplace_back("openimageio", ORBIT_OIIO_VERSION);
#endif
    if (const std::string s = detail::simplifier_version(); !s.empty()) v.emplace_back("meshoptimizer", s);
    return v;
}

Texture read_texture(const std::string& path) {
    const std::vector<uint8_t> bytes = detail::read_file(path);
    return detail::decode(path, bytes.data(), bytes.size(), path);
}

Texture read_texture_memory(const uint8_t* data, size_t size, const std::string& hint) {
    return detail::decode(hint, data, size, hint);
}

void write_image(const std::string& path, const uint8_t* rgba, int width, int height,
                 int channels) {
    std::vector<uint8_t> straight;
    if (channels == 4) {
        // Straight alpha converted here, exactly as orbitnet.render.unpremultiply does
        // (rgb * 255 / alpha rounded, black where alpha is 0), so that premultiplying on reading,
        // (rgb * alpha + 127) / 255, gives the render back; OpenImageIO's own conversion rounds
        // differently and came back a level off at edges. The data is then written as it is.
        straight.resize(size_t(width) * height * 4);
        for (size_t i = 0; i < straight.size(); i += 4) {
            const unsigned a = rgba[i + 3];
            for (int k = 0; k < 3; ++k)
                straight[i + k] = a == 0 ? 0 : uint8_t(std::min(255u, (rgba[i + k] * 255u + a / 2) / a));
            straight[i + 3] = uint8_t(a);
        }
        rgba = straight.data();
    }
    std::string why;
    if (detail::builtin_writes(path)) {
        ORBIT_CHECK(detail::encode_builtin(path, rgba, width, height, channels, &why), path, ": ", why);
        return;
    }
    const detail::OiioPlugin& p = detail::oiio();
    ORBIT_CHECK(p.write, path, ": no image writer for this file name (built-in: .png, .jpg, .bmp, .tga; ",
                p.unavailable, ")");
    char err[1024] = {0};
    ORBIT_CHECK(p.write(path.c_str(), rgba, width, height, channels, channels == 4, err, sizeof err) == 0, path,
                ": ", err);
}

}  // namespace orbit
