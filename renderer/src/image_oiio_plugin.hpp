#pragma once
// The C interface of liborbit_oiio.so (image_oiio_plugin.cpp), which image_io.cpp loads with
// dlopen. Every function returns 0 on success and otherwise 1 with a message in `err`.
#include <cstddef>
#include <cstdint>

#define ORBIT_OIIO_ABI 1
#define ORBIT_OIIO_EXPORT __attribute__((visibility("default")))

extern "C" {
/// ORBIT_OIIO_ABI of the plugin (a plugin of another version is not used).
typedef int (*orbit_oiio_abi_fn)();
/// OpenImageIO's version string.
typedef const char* (*orbit_oiio_version_fn)();
/// Decode `path` (data == nullptr) or `size` bytes at `data` (`path` then only names the format)
/// to 8-bit rows, top row first; `*pixels` is released with orbit_oiio_free.
typedef int (*orbit_oiio_read_fn)(const char* path, const uint8_t* data, size_t size, int* width, int* height,
                                  int* channels, uint8_t** pixels, char* err, size_t err_size);
typedef void (*orbit_oiio_free_fn)(uint8_t* pixels);
/// Write 8-bit rows, top row first, by the file's extension.
typedef int (*orbit_oiio_write_fn)(const char* path, const uint8_t* pixels, int width, int height, int channels,
                                   int unassociated_alpha, char* err, size_t err_size);
}
