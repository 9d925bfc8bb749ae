// Built-in image codecs: stb_image / stb_image_write (Debian's libstb-dev, header-only) and an
// SGI reader of our own. Decoded pixels equal OpenImageIO's for 8-bit files (tests/test_image_decode).
#include "image_builtin.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>

// Compiled into this file only, with internal linkage, so that another copy of stb in the
// process (some libraries embed one) cannot clash. Formats whose 8-bit rendering stb would tone
// map (HDR) or only partly support (PSD, PIC) are left to OpenImageIO.
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_ONLY_JPEG
#define STBI_ONLY_BMP
#define STBI_ONLY_TGA
#define STBI_ONLY_GIF
#define STBI_ONLY_PNM
#define STBI_NO_STDIO
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STBI_WRITE_NO_STDIO
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#ifndef ORBIT_STB_IMAGE_VERSION
#define ORBIT_STB_IMAGE_VERSION "unknown"
#endif
#ifndef ORBIT_STB_IMAGE_WRITE_VERSION
#define ORBIT_STB_IMAGE_WRITE_VERSION "unknown"
#endif

namespace orbit::detail {
namespace {

constexpr size_t kMaxPixels = size_t(1) << 28;  // as the OpenImageIO path allows

unsigned be16(const uint8_t* p) { return unsigned(p[0]) << 8 | p[1]; }
uint32_t be32(const uint8_t* p) { return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; }
uint8_t to8(unsigned v16) { return uint8_t((v16 * 255u + 32767u) / 65535u); }

/// One RLE row of `n` values of `bpc` bytes from data[begin, end) into row[0, n). SGI's runs: a
/// count byte (or short); bit 7 set: that many literal values follow; clear: the next value
/// repeats that many times; a count of 0 ends the row.
bool expand_rle_row(const uint8_t* data, size_t begin, size_t end, int bpc, size_t n, unsigned* row) {
    size_t at = begin, x = 0;
    auto value = [&](size_t i) { return bpc == 1 ? unsigned(data[i]) : be16(data + i); };
    while (at + bpc <= end) {
        const unsigned c = value(at);
        at += bpc;
        const size_t count = c & 0x7f;
        if (count == 0) return x == n;
        if (x + count > n) return false;
        if (c & 0x80) {
            if (at + count * bpc > end) return false;
            for (size_t i = 0; i < count; ++i, at += bpc) row[x++] = value(at);
        } else {
            if (at + bpc > end) return false;
            const unsigned v = value(at);
            at += bpc;
            for (size_t i = 0; i < count; ++i) row[x++] = v;
        }
    }
    return x == n;  // a row that fills up without its end marker is accepted
}

bool fail(std::string* why, const std::string& text) {
    *why = text;
    return false;
}

}  // namespace

bool is_sgi(const uint8_t* data, size_t size) { return size >= 2 && be16(data) == 474; }

bool decode_sgi(const uint8_t* data, size_t size, Pixels* out, std::string* why) {
    if (!is_sgi(data, size)) return fail(why, "not an SGI image");
    if (size < 512) return fail(why, "truncated SGI image (shorter than its 512-byte header)");
    const int storage = data[2], bpc = data[3];
    const unsigned dimension = be16(data + 4);
    const size_t xs = be16(data + 6);
    const size_t ys = dimension >= 2 ? be16(data + 8) : 1;
    const size_t zs = dimension >= 3 ? be16(data + 10) : 1;
    const uint32_t colormap = be32(data + 104);
    if (storage > 1 || (bpc != 1 && bpc != 2) || dimension < 1 || dimension > 3)
        return fail(why, "unsupported SGI header (storage " + std::to_string(storage) + ", " + std::to_string(bpc) +
                             " bytes a channel, dimension " + std::to_string(dimension) + ")");
    if (colormap != 0) return fail(why, "colour-mapped SGI images are not supported");
    if (xs == 0 || ys == 0 || zs == 0 || xs * ys > kMaxPixels)
        return fail(why, "unsupported SGI dimensions " + std::to_string(xs) + "x" + std::to_string(ys));
    const size_t nc = std::min<size_t>(zs, 4);
    out->width = int(xs), out->height = int(ys), out->channels = int(nc);
    out->data.assign(xs * ys * nc, 0);
    std::vector<unsigned> row(xs);
    // Channels are stored one after the other, each as rows from the bottom up.
    for (size_t z = 0; z < nc; ++z) {
        for (size_t y = 0; y < ys; ++y) {
            if (storage == 0) {
                const size_t at = 512 + ((z * ys + y) * xs) * bpc;
                if (at + xs * bpc > size) return fail(why, "truncated SGI image data");
                for (size_t x = 0; x < xs; ++x) row[x] = bpc == 1 ? data[at + x] : be16(data + at + 2 * x);
            } else {
                const size_t table = 512, entry = (z * ys + y) * 4, tables = ys * zs * 4;
                if (table + 2 * tables > size) return fail(why, "truncated SGI run-length tables");
                const size_t begin = be32(data + table + entry), length = be32(data + table + tables + entry);
                if (begin > size || length > size - begin) return fail(why, "an SGI row lies outside the file");
                if (!expand_rle_row(data, begin, begin + length, bpc, xs, row.data()))
                    return fail(why, "bad SGI run lengths in row " + std::to_string(y) + " of channel " + std::to_string(z));
            }
            uint8_t* dst = &out->data[((ys - 1 - y) * xs) * nc + z];  // bottom-up rows to top first
            for (size_t x = 0; x < xs; ++x) dst[x * nc] = bpc == 1 ? uint8_t(row[x]) : to8(row[x]);
        }
    }
    return true;
}

bool decode_stb(const uint8_t* data, size_t size, Pixels* out, std::string* why) {
    if (size > size_t(INT32_MAX)) return fail(why, "file too large");
    const auto* p = reinterpret_cast<const stbi_uc*>(data);
    const int len = int(size);
    int w = 0, h = 0, nc = 0;
    if (!stbi_info_from_memory(p, len, &w, &h, &nc)) return fail(why, stbi_failure_reason());
    if (w <= 0 || h <= 0 || nc <= 0 || size_t(w) * size_t(h) > kMaxPixels)
        return fail(why, "unsupported image dimensions " + std::to_string(w) + "x" + std::to_string(h));
    out->width = w, out->height = h, out->channels = nc;
    out->data.resize(size_t(w) * h * nc);
    if (stbi_is_16_bit_from_memory(p, len)) {
        stbi_us* v = stbi_load_16_from_memory(p, len, &w, &h, &nc, 0);
        if (!v) return fail(why, stbi_failure_reason());
        for (size_t i = 0; i < out->data.size(); ++i) out->data[i] = to8(v[i]);
        stbi_image_free(v);
    } else {
        stbi_uc* v = stbi_load_from_memory(p, len, &w, &h, &nc, 0);
        if (!v) return fail(why, stbi_failure_reason());
        std::memcpy(out->data.data(), v, out->data.size());
        stbi_image_free(v);
    }
    return true;
}

bool decode_builtin(const uint8_t* data, size_t size, Pixels* out, std::string* why) {
    if (is_sgi(data, size)) return decode_sgi(data, size, out, why);
    return decode_stb(data, size, out, why);
}

namespace {

std::string lower_extension(const std::string& path) {
    const auto slash = path.find_last_of('/');
    const auto dot = path.find_last_of('.');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
    std::string ext = path.substr(dot + 1);
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    return ext;
}

void append_bytes(void* context, void* data, int size) {
    auto* v = static_cast<std::vector<uint8_t>*>(context);
    v->insert(v->end(), static_cast<uint8_t*>(data), static_cast<uint8_t*>(data) + size);
}

}  // namespace

bool builtin_writes(const std::string& path) {
    const std::string e = lower_extension(path);
    return e == "png" || e == "jpg" || e == "jpeg" || e == "bmp" || e == "tga";
}

bool encode_builtin(const std::string& path, const uint8_t* pixels, int width, int height, int channels,
                    std::string* why) {
    const std::string e = lower_extension(path);
    std::vector<uint8_t> bytes;
    int ok = 0;
    if (e == "png")
        ok = stbi_write_png_to_func(append_bytes, &bytes, width, height, channels, pixels, width * channels);
    else if (e == "jpg" || e == "jpeg")
        ok = stbi_write_jpg_to_func(append_bytes, &bytes, width, height, channels, pixels, 95);
    else if (e == "bmp")
        ok = stbi_write_bmp_to_func(append_bytes, &bytes, width, height, channels, pixels);
    else if (e == "tga")
        ok = stbi_write_tga_to_func(append_bytes, &bytes, width, height, channels, pixels);
    else
        return fail(why, "no built-in image writer for this file name");
    if (!ok) return fail(why, "cannot encode the image");
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return fail(why, std::string("cannot open for writing: ") + std::strerror(errno));
    const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
    const bool closed = std::fclose(f) == 0;
    if (!written || !closed) return fail(why, std::string("cannot write: ") + std::strerror(errno));
    return true;
}

const char* builtin_codec_version() {
    return "stb_image " ORBIT_STB_IMAGE_VERSION ", stb_image_write " ORBIT_STB_IMAGE_WRITE_VERSION;
}

}  // namespace orbit::detail
