// In-process import with assimp (run inside the orbit_import helper by default).
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <sys/stat.h>

#include <assimp/version.h>

#include <assimp/Importer.hpp>
#include <cctype>
#include <map>

#include "orbit/check.hpp"
#include "orbit/mesh.hpp"

namespace orbit {
namespace {

std::string directory_of(const std::string& path) {
    const auto slash = path.find_last_of('/');
    return slash == std::string::npos ? std::string(".") : path.substr(0, slash);
}

bool is_file(const std::string& path) {
    struct stat st{};
    return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

/// Resolve a material's texture reference relative to the mesh file; "" if nothing exists.
std::string resolve_texture(const std::string& mesh_dir, std::string ref) {
    for (char& c : ref)
        if (c == '\\') c = '/';
    if (!ref.empty() && ref[0] == '/' && is_file(ref)) return ref;
    const std::string direct = mesh_dir + "/" + ref;
    if (is_file(direct)) return direct;
    // Exporters often store paths from another machine: try the bare file name as well.
    const auto slash = ref.find_last_of('/');
    const std::string base = slash == std::string::npos ? ref : ref.substr(slash + 1);
    for (const std::string& dir : {mesh_dir, mesh_dir + "/../images", mesh_dir + "/textures"}) {
        if (is_file(dir + "/" + base)) return dir + "/" + base;
    }
    return "";
}

Texture decode_embedded(const aiTexture* tex, const std::string& label) {
    if (tex->mHeight == 0) {  // compressed (PNG/JPEG bytes), mWidth is the byte count
        std::string hint = std::string("embedded.") + (tex->achFormatHint[0] ? tex->achFormatHint : "png");
        Texture t = read_texture_memory(reinterpret_cast<const uint8_t*>(tex->pcData), tex->mWidth, hint);
        t.source = label;
        return t;
    }
    Texture t;
    t.width = static_cast<int>(tex->mWidth);
    t.height = static_cast<int>(tex->mHeight);
    t.source = label;
    t.rgba.resize(size_t(t.width) * t.height * 4);
    for (int y = 0; y < t.height; ++y)  // aiTexel rows are top first; store bottom first
        for (int x = 0; x < t.width; ++x) {
            const aiTexel& s = tex->pcData[size_t(t.height - 1 - y) * t.width + x];
            uint8_t* d = &t.rgba[(size_t(y) * t.width + x) * 4];
            d[0] = s.r, d[1] = s.g, d[2] = s.b, d[3] = s.a;
        }
    return t;
}

}  // namespace

std::string assimp_version() {
    return std::to_string(aiGetVersionMajor()) + "." + std::to_string(aiGetVersionMinor()) + "." +
           std::to_string(aiGetVersionPatch());
}

MeshData import_mesh_in_process(const std::string& path) {
    ORBIT_CHECK(is_file(path), path, ": no such file");
    Assimp::Importer importer;
    importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    importer.SetPropertyBool(AI_CONFIG_PP_FD_REMOVE, true);
    const unsigned flags = aiProcess_Triangulate | aiProcess_PreTransformVertices |
                           aiProcess_GenSmoothNormals | aiProcess_JoinIdenticalVertices |
                           aiProcess_SortByPType | aiProcess_FindDegenerates |
                           aiProcess_ValidateDataStructure;
    const aiScene* scene = importer.ReadFile(path, flags);
    ORBIT_CHECK(scene, path, ": assimp could not import the file: ", importer.GetErrorString());
    ORBIT_CHECK(scene->mNumMeshes > 0, path, ": the scene contains no meshes");
    // assimp 5.2's JoinIdenticalVertices ignores vertex colours: corners of differently coloured
    // faces that share a position and normal are merged and take one face's colour. A file with
    // vertex colours is therefore imported again without the join (files without them, such as
    // the TORCS cars, keep the first import unchanged).
    bool has_colors = false;
    for (unsigned mi = 0; mi < scene->mNumMeshes; ++mi) has_colors |= scene->mMeshes[mi]->mColors[0] != nullptr;
    if (has_colors) {
        scene = importer.ReadFile(path, flags & ~unsigned(aiProcess_JoinIdenticalVertices));
        ORBIT_CHECK(scene, path, ": assimp could not import the file: ", importer.GetErrorString());
        ORBIT_CHECK(scene->mNumMeshes > 0, path, ": the scene contains no meshes");
    }

    MeshData out;
    out.name = path;
    const std::string dir = directory_of(path);
    std::map<std::string, int> texture_index;  // decoded once per file even if shared

    for (unsigned i = 0; i < scene->mNumMaterials; ++i) {
        const aiMaterial* mat = scene->mMaterials[i];
        Material m;
        aiString name;
        if (mat->Get(AI_MATKEY_NAME, name) == AI_SUCCESS) m.name = name.C_Str();
        aiColor4D c(0.8f, 0.8f, 0.8f, 1.f);
        if (aiGetMaterialColor(mat, AI_MATKEY_BASE_COLOR, &c) != AI_SUCCESS)
            aiGetMaterialColor(mat, AI_MATKEY_COLOR_DIFFUSE, &c);
        float opacity = 1.f;
        if (mat->Get(AI_MATKEY_OPACITY, opacity) == AI_SUCCESS) c.a *= opacity;
        m.diffuse = {c.r, c.g, c.b, c.a};

        aiString ref;
        bool has_ref = mat->GetTexture(aiTextureType_DIFFUSE, 0, &ref) == AI_SUCCESS ||
                       mat->GetTexture(aiTextureType_BASE_COLOR, 0, &ref) == AI_SUCCESS;
        if (has_ref && ref.length > 0) {
            const std::string key = ref.C_Str();
            if (auto it = texture_index.find(key); it != texture_index.end()) {
                m.texture = it->second;
            } else {
                try {
                    Texture t;
                    if (const aiTexture* emb = scene->GetEmbeddedTexture(ref.C_Str())) {
                        t = decode_embedded(emb, "embedded:" + key);
                    } else {
                        const std::string file = resolve_texture(dir, key);
                        ORBIT_CHECK(!file.empty(), "texture '", key, "' not found next to ", path);
                        t = read_texture(file);
                    }
                    out.textures.push_back(std::move(t));
                    m.texture = static_cast<int>(out.textures.size()) - 1;
                } catch (const std::exception& e) {
                    out.warnings.push_back(std::string(e.what()) + "; material '" + m.name +
                                           "' uses its diffuse colour instead");
                    m.texture = -1;
                }
                texture_index[key] = m.texture;
            }
        }
        out.materials.push_back(m);
    }

    for (unsigned mi = 0; mi < scene->mNumMeshes; ++mi) {
        const aiMesh* mesh = scene->mMeshes[mi];
        if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
        const uint32_t base = static_cast<uint32_t>(out.vertices.size());
        for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
            Vertex vx{};
            vx.position[0] = mesh->mVertices[v].x;
            vx.position[1] = mesh->mVertices[v].y;
            vx.position[2] = mesh->mVertices[v].z;
            if (mesh->mNormals) {
                vx.normal[0] = mesh->mNormals[v].x;
                vx.normal[1] = mesh->mNormals[v].y;
                vx.normal[2] = mesh->mNormals[v].z;
            }
            if (mesh->mTextureCoords[0]) {
                vx.uv[0] = mesh->mTextureCoords[0][v].x;
                vx.uv[1] = mesh->mTextureCoords[0][v].y;
            }
            if (mesh->mColors[0]) {
                const aiColor4D& c = mesh->mColors[0][v];
                auto q = [](float f) {
                    return static_cast<uint8_t>(f <= 0.f ? 0 : f >= 1.f ? 255 : f * 255.f + 0.5f);
                };
                vx.color[0] = q(c.r), vx.color[1] = q(c.g), vx.color[2] = q(c.b), vx.color[3] = q(c.a);
            } else {
                vx.color[0] = vx.color[1] = vx.color[2] = vx.color[3] = 255;
            }
            vx.material = mesh->mMaterialIndex;
            out.vertices.push_back(vx);
        }
        for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
            const aiFace& face = mesh->mFaces[f];
            if (face.mNumIndices != 3) continue;
            for (int k = 0; k < 3; ++k) out.indices.push_back(base + face.mIndices[k]);
        }
    }
    ORBIT_CHECK(!out.indices.empty(), path, ": the scene contains no triangles");
    // Formats without materials (PLY, OBJ without .mtl) get assimp's grey default material; it
    // must not darken the file's own vertex colours.
    for (unsigned mi = 0; mi < scene->mNumMeshes; ++mi) {
        const aiMesh* mesh = scene->mMeshes[mi];
        Material& m = out.materials[mesh->mMaterialIndex];
        if (mesh->mColors[0] && m.name == AI_DEFAULT_MATERIAL_NAME && m.texture < 0)
            m.diffuse = {1.f, 1.f, 1.f, m.diffuse[3]};
    }
    return out;
}

}  // namespace orbit
