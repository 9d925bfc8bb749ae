// liborbit_oiio.so: OpenImageIO behind a small C interface, loaded with dlopen by image_io.cpp
// only when a file is in a format the built-in codecs do not handle (TIFF, DDS, EXR, HDR, ...),
// so that no binary pays OpenImageIO's ~260 shared libraries at start-up. The interface is
// declared in image_oiio_plugin.hpp; nothing here throws across it.
#include "image_oiio_plugin.hpp"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

namespace {

namespace OIIO = OIIO_NAMESPACE;

int report(char* err, size_t err_size, const std::string& text) {
    if (err && err_size > 0) {
        std::strncpy(err, text.c_str(), err_size - 1);
        err[err_size - 1] = '\0';
    }
    return 1;
}

}  // namespace

extern "C" {

ORBIT_OIIO_EXPORT int orbit_oiio_abi() { return ORBIT_OIIO_ABI; }

ORBIT_OIIO_EXPORT const char* orbit_oiio_version() { return OIIO_VERSION_STRING; }

ORBIT_OIIO_EXPORT int orbit_oiio_read(const char* path, const uint8_t* data, size_t size, int* width, int* height,
                                      int* channels, uint8_t** pixels, char* err, size_t err_size) {
    try {
        // Straight (unassociated) alpha as the file holds it, as the built-in decoders give it:
        // OpenImageIO would otherwise premultiply PNG and TGA colours by their alpha.
        OIIO::ImageSpec config;
        config.attribute("oiio:UnassociatedAlpha", 1);
        std::unique_ptr<OIIO::Filesystem::IOMemReader> proxy;
        if (data) proxy = std::make_unique<OIIO::Filesystem::IOMemReader>(const_cast<uint8_t*>(data), size);
        auto in = OIIO::ImageInput::open(path, &config, proxy.get());
        if (!in) return report(err, err_size, "cannot read image: " + OIIO::geterror());
        const OIIO::ImageSpec& spec = in->spec();
        const int w = spec.width, h = spec.height, nc = spec.nchannels;
        if (!(w > 0 && h > 0 && nc > 0 && size_t(w) * size_t(h) <= (size_t(1) << 28)))
            return report(err, err_size,
                          "unsupported image dimensions " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                              std::to_string(nc));
        auto* out = static_cast<uint8_t*>(std::malloc(size_t(w) * h * nc));
        if (!out) return report(err, err_size, "out of memory");
        if (!in->read_image(0, 0, 0, nc, OIIO::TypeDesc::UINT8, out)) {
            std::free(out);
            return report(err, err_size, "cannot decode image: " + in->geterror());
        }
        in->close();
        *width = w, *height = h, *channels = nc, *pixels = out;
        return 0;
    } catch (const std::exception& e) {
        return report(err, err_size, std::string("cannot read image: ") + e.what());
    }
}

ORBIT_OIIO_EXPORT void orbit_oiio_free(uint8_t* pixels) { std::free(pixels); }

ORBIT_OIIO_EXPORT int orbit_oiio_write(const char* path, const uint8_t* pixels, int width, int height, int channels,
                                       int unassociated_alpha, char* err, size_t err_size) {
    try {
        auto out = OIIO::ImageOutput::create(path);
        if (!out) return report(err, err_size, "no image writer for this file name: " + OIIO::geterror());
        OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
        if (unassociated_alpha) spec.attribute("oiio:UnassociatedAlpha", 1);
        if (!out->open(path, spec)) return report(err, err_size, "cannot open for writing: " + out->geterror());
        if (!out->write_image(OIIO::TypeDesc::UINT8, pixels))
            return report(err, err_size, "cannot write: " + out->geterror());
        if (!out->close()) return report(err, err_size, "cannot finish writing: " + out->geterror());
        return 0;
    } catch (const std::exception& e) {
        return report(err, err_size, std::string("cannot write: ") + e.what());
    }
}

}  // extern "C"
