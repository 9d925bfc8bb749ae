// orbit_import PATH: import one mesh file with assimp and write it to stdout in the wire format
// of orbit::serialize_mesh(). Run by orbit::import_mesh_isolated() as a child process so that an
// importer crash or hang costs only this process. Exit status 0 on success, 3 on an import error
// (message on stderr), 2 on bad usage.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "orbit/mesh.hpp"

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s MESH_FILE\n(internal helper of orbitnet: imports one mesh "
                             "with assimp and writes it to stdout)\n", argv[0]);
        return 2;
    }
    if (isatty(STDOUT_FILENO)) {
        std::fprintf(stderr, "%s: refusing to write binary mesh data to a terminal\n", argv[0]);
        return 2;
    }
    try {
        const orbit::MeshData mesh = orbit::import_mesh_in_process(argv[1]);
        const std::vector<uint8_t> blob = orbit::serialize_mesh(mesh);
        size_t done = 0;
        while (done < blob.size()) {
            const ssize_t n = write(STDOUT_FILENO, blob.data() + done, blob.size() - done);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) {
                std::fprintf(stderr, "%s: cannot write to stdout: %s\n", argv[1], std::strerror(errno));
                return 3;
            }
            done += size_t(n);
        }
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 3;
    }
}
