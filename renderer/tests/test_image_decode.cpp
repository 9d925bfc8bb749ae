// The built-in image codecs (stb_image and the SGI reader) decode to the same pixels as
// OpenImageIO: TORCS's SGI textures (RLE), SGI files written here (verbatim, 8 and 16 bits a
// channel, 1 to 4 channels) and PNGs of 1 to 4 channels written by either library. With
// ORBIT_WITH_OIIO=OFF (or no plugin) the comparisons are skipped and only the built-in checks run.
#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "expect.hpp"
#include "image_builtin.hpp"
#include "orbit/check.hpp"
#include "orbit/mesh.hpp"

namespace {

bool same(const orbit::Texture& a, const orbit::Texture& b) {
    return a.width == b.width && a.height == b.height && a.rgba == b.rgba;
}

std::vector<std::string> torcs_textures() {
    std::vector<std::string> out;
    const std::string root = ORBIT_TORCS_DIR;
    if (DIR* d = opendir(root.c_str())) {
        while (const dirent* e = readdir(d)) {
            const std::string car = e->d_name;
            if (car[0] == '.') continue;
            if (DIR* c = opendir((root + "/" + car).c_str())) {
                while (const dirent* f = readdir(c)) {
                    const std::string n = f->d_name;
                    if (n.size() > 4 && n.substr(n.size() - 4) == ".rgb") out.push_back(root + "/" + car + "/" + n);
                }
                closedir(c);
            }
        }
        closedir(d);
    }
    return out;
}

void put16(std::vector<uint8_t>& v, size_t at, unsigned x) { v[at] = uint8_t(x >> 8), v[at + 1] = uint8_t(x); }

/// A verbatim SGI image, w x h, nc channels of bpc bytes, values from a simple pattern.
std::vector<uint8_t> sgi_verbatim(int w, int h, int nc, int bpc) {
    std::vector<uint8_t> v(512 + size_t(w) * h * nc * bpc, 0);
    put16(v, 0, 474);
    v[2] = 0, v[3] = uint8_t(bpc);
    put16(v, 4, nc == 1 ? 2 : 3);
    put16(v, 6, unsigned(w)), put16(v, 8, unsigned(h)), put16(v, 10, unsigned(nc));
    put16(v, 14, 0), put16(v, 18, bpc == 1 ? 255 : 65535);  // pixmin, pixmax (low halves)
    size_t at = 512;
    for (int z = 0; z < nc; ++z)
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const unsigned val = (x * 37u + y * 101u + z * 53u) * (bpc == 1 ? 1u : 257u) + (bpc == 1 ? 0u : x * 7u);
                if (bpc == 1) v[at++] = uint8_t(val);
                else put16(v, at, val & 0xffff), at += 2;
            }
    return v;
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
}

std::vector<uint8_t> pattern(int w, int h, int nc) {
    std::vector<uint8_t> px(size_t(w) * h * nc);
    for (size_t i = 0; i < px.size(); ++i) px[i] = uint8_t((i * 2654435761u) >> 13);
    return px;
}

}  // namespace

int main() {
    char tmpl[] = "/tmp/orbit_image_decode_XXXXXX";
    const std::string dir = mkdtemp(tmpl);
    std::string why;
    const bool oiio = orbit::detail::oiio_available(&why);
    if (!oiio) std::printf("OpenImageIO comparisons skipped: %s\n", why.c_str());

    // TORCS's textures: RLE SGI, 4 channels.
    const std::vector<std::string> torcs = torcs_textures();
    EXPECT(torcs.size() >= 12);
    for (const std::string& f : torcs) {
        const orbit::Texture mine = orbit::read_texture(f);
        EXPECT(mine.width > 0 && mine.rgba.size() == size_t(mine.width) * mine.height * 4);
        if (oiio) {
            const bool ok = same(mine, orbit::detail::read_texture_oiio(f));
            if (!ok) std::fprintf(stderr, "  differs from OpenImageIO: %s\n", f.c_str());
            EXPECT(ok);
        }
    }

    // SGI written here: verbatim, 8 and 16 bits, 1 to 4 channels, odd sizes.
    for (int bpc : {1, 2})
        for (int nc : {1, 2, 3, 4}) {
            const std::string f = dir + "/v" + std::to_string(bpc) + std::to_string(nc) + ".rgb";
            write_bytes(f, sgi_verbatim(7, 5, nc, bpc));
            const orbit::Texture mine = orbit::read_texture(f);
            EXPECT(mine.width == 7 && mine.height == 5);
            if (oiio) {
                const bool ok = same(mine, orbit::detail::read_texture_oiio(f));
                if (!ok) std::fprintf(stderr, "  differs from OpenImageIO: %s\n", f.c_str());
                EXPECT(ok);
            }
        }
    // Bottom-up rows: the file's first row is the texture's first (bottom) row.
    {
        const std::vector<uint8_t> v = sgi_verbatim(7, 5, 1, 1);
        const orbit::Texture t = orbit::read_texture_memory(v.data(), v.size(), "x.rgb");
        EXPECT(t.rgba[0] == v[512] && t.rgba[4 * 7] == v[512 + 7] && t.rgba[3] == 255);
    }

    // PNG of 1 to 4 channels, written by the built-in writer and (when present) by OpenImageIO.
    for (int nc : {1, 2, 3, 4}) {
        const std::vector<uint8_t> px = pattern(9, 6, nc);
        const std::string f = dir + "/p" + std::to_string(nc) + ".png";
        EXPECT(orbit::detail::encode_builtin(f, px.data(), 9, 6, nc, &why));
        const orbit::Texture mine = orbit::read_texture(f);
        // Top row first in the file, bottom row first in the texture; grey is replicated.
        EXPECT(mine.rgba[0] == px[size_t(5) * 9 * nc] && mine.rgba[size_t(5) * 9 * 4] == px[0]);
        if (oiio) {
            EXPECT(same(mine, orbit::detail::read_texture_oiio(f)));
            // A format stb neither writes nor reads goes to OpenImageIO both ways.
            const std::string tif = dir + "/q" + std::to_string(nc) + ".tif";
            orbit::write_image(tif, px.data(), 9, 6, nc);
            EXPECT(same(orbit::read_texture(tif), orbit::detail::read_texture_oiio(tif)));
        }
    }

    // A JPEG decodes the same in every build (stb's decoder); against libjpeg it may differ by a level or two.
    {
        const std::vector<uint8_t> px = pattern(16, 16, 3);
        const std::string f = dir + "/j.jpg";
        EXPECT(orbit::detail::encode_builtin(f, px.data(), 16, 16, 3, &why));
        const orbit::Texture mine = orbit::read_texture(f);
        EXPECT(mine.width == 16 && mine.height == 16);
        if (oiio) {
            const orbit::Texture ref = orbit::detail::read_texture_oiio(f);
            long total = 0;
            for (size_t i = 0; i < mine.rgba.size(); ++i) total += std::abs(int(mine.rgba[i]) - int(ref.rgba[i]));
            std::printf("JPEG, stb against OpenImageIO: mean absolute difference %.3f levels\n",
                        double(total) / double(mine.rgba.size()));
            EXPECT(double(total) / double(mine.rgba.size()) < 2.0);
        }
    }

    // Failures name the file and the reason.
    {
        const std::string f = dir + "/bad.rgb";
        std::vector<uint8_t> v = sgi_verbatim(7, 5, 3, 1);
        v.resize(600);
        write_bytes(f, v);
        EXPECT(throws<orbit::RenderError>([&] { orbit::read_texture(f); }, "bad.rgb: "));
        std::vector<uint8_t> rle = sgi_verbatim(4, 2, 1, 1);
        rle[2] = 1;  // RLE with tables pointing past the end
        std::fill(rle.begin() + 512, rle.end(), uint8_t(0xff));
        orbit::detail::Pixels px;
        EXPECT(!orbit::detail::decode_sgi(rle.data(), rle.size(), &px, &why) && !why.empty());
        const std::string junk = dir + "/junk.png";
        write_bytes(junk, {1, 2, 3, 4, 5});
        EXPECT(throws<orbit::RenderError>([&] { orbit::read_texture(junk); }, "junk.png: cannot"));
        EXPECT(throws<orbit::RenderError>([&] { orbit::read_texture(dir + "/absent.png"); }, "absent.png: cannot read image"));
    }

    if (failures == 0) std::printf("image decode: %zu TORCS textures, all checks passed\n", torcs.size());
    return failures == 0 ? 0 : 1;
}
