#pragma once
// Image decoders and encoders built into the library (no OpenImageIO): stb_image for PNG, JPEG,
// BMP, TGA, GIF and PNM, stb_image_write for PNG, JPEG, BMP and TGA, and the SGI reader below
// (.rgb, .rgba, .bw, .sgi: TORCS's textures). Private to the library (image_io.cpp, tests).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "orbit/mesh.hpp"

namespace orbit::detail {

/// Decoded 8-bit pixels, rows top first, `channels` interleaved values a pixel (1 to 4).
struct Pixels {
    int width = 0;
    int height = 0;
    int channels = 0;
    std::vector<uint8_t> data;
};

/// Whether `data` starts with the SGI image magic number (474, big-endian).
bool is_sgi(const uint8_t* data, size_t size);

/**
 * Decode an SGI image (verbatim or RLE, 1 or 2 bytes a channel, 1 to 4 channels; more channels
 * than 4 keep their first 4). 16-bit channels are rounded to 8 bits, v * 255 / 65535. Returns
 * false with `*why` set for a file it cannot read (truncated, colour-mapped, bad run lengths).
 */
bool decode_sgi(const uint8_t* data, size_t size, Pixels* out, std::string* why);

/// Decode with stb_image (PNG, JPEG, BMP, TGA, GIF's first frame, PNM); 16-bit PNG and PNM are
/// rounded to 8 bits as decode_sgi() does. False with `*why` (stb's reason) otherwise.
bool decode_stb(const uint8_t* data, size_t size, Pixels* out, std::string* why);

/// The built-in decoders in turn: SGI by its magic number, then stb_image.
bool decode_builtin(const uint8_t* data, size_t size, Pixels* out, std::string* why);

/// Whether encode_builtin() writes files of this name (.png, .jpg, .jpeg, .bmp, .tga; any case).
bool builtin_writes(const std::string& path);

/// Write 8-bit rows (top row first) with stb_image_write by the file's extension; false with
/// `*why` when the file cannot be written.
bool encode_builtin(const std::string& path, const uint8_t* pixels, int width, int height, int channels,
                    std::string* why);

/// "stb_image 2.27, stb_image_write 1.16" style version of the built-in codecs.
const char* builtin_codec_version();

// image_io.cpp: OpenImageIO through liborbit_oiio.so, loaded on first use. The plugin is looked
// for beside the binary this code is linked into and in its bin/ folder; ORBITNET_OIIO_PLUGIN
// names another file, or, set to the empty string, switches OpenImageIO off.

/// Whether OpenImageIO can be used; otherwise `*why` (may be null) says why not.
bool oiio_available(std::string* why);
/// Decode a file with OpenImageIO alone (the reference the built-in decoders are tested against).
Texture read_texture_oiio(const std::string& path);

}  // namespace orbit::detail
