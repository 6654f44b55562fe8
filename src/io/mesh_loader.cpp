// Loading triangle meshes through assimp: every mesh of the scene merged into one indexed mesh.
#include "hlbvh/mesh_io.hpp"

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <system_error>

#include "hlbvh/errors.hpp"

namespace hlbvh {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw InvalidInput("cannot load '" + path + "': " + what);
}

// assimp's messages can span lines; the contract is one line per error.
std::string one_line(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

std::string mesh_name(const aiMesh& m, unsigned index) {
  std::string name = "mesh " + std::to_string(index);
  if (m.mName.length > 0) name += " ('" + std::string(m.mName.C_Str()) + "')";
  return name;
}

void check_face_indices(const std::string& path, const aiMesh& mesh, unsigned m, unsigned f) {
  const aiFace& face = mesh.mFaces[f];
  for (unsigned k = 0; k < face.mNumIndices; ++k) {
    if (face.mIndices[k] >= mesh.mNumVertices) {
      fail(path, mesh_name(mesh, m) + ", face " + std::to_string(f) + ": vertex index " +
                     std::to_string(face.mIndices[k]) + " out of range (" +
                     std::to_string(mesh.mNumVertices) + " vertices)");
    }
  }
}

void check_indices(const std::string& path, const aiScene& scene) {
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh& mesh = *scene.mMeshes[m];
    if (mesh.mNumFaces > 0 && mesh.mFaces == nullptr) {
      fail(path, mesh_name(mesh, m) + ": no faces");
    }
    if (mesh.mNumVertices > 0 && mesh.mVertices == nullptr) {
      fail(path, mesh_name(mesh, m) + ": no vertex positions");
    }
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      if (mesh.mFaces[f].mNumIndices > 0 && mesh.mFaces[f].mIndices == nullptr) {
        fail(path, mesh_name(mesh, m) + ", face " + std::to_string(f) + ": no indices");
      }
      check_face_indices(path, mesh, m, f);
    }
  }
}

/// Bytes of a PLY scalar type, 0 for an unknown one.
std::uint64_t ply_type_bytes(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

/// The fewest bytes the elements of a binary PLY header need: every scalar property, and every
/// list's count, plus three indices for a face list (fewer make no triangle). An unknown type
/// gives 0 (no claim). Saturates instead of overflowing on hostile counts.
std::uint64_t ply_min_body_bytes(const std::string& header) {
  std::istringstream lines(header);
  std::string line;
  std::uint64_t total = 0, count = 0, per = 0;
  bool face = false;
  auto close = [&] {
    const std::uint64_t add = per == 0 ? 0 : (count > UINT64_MAX / per ? UINT64_MAX : count * per);
    total = add > UINT64_MAX - total ? UINT64_MAX : total + add;
    per = 0;
  };
  while (std::getline(lines, line)) {
    std::istringstream w(line);
    std::string key, a, b;
    w >> key;
    if (key == "element") {
      close();
      w >> a >> count;
      if (!w) return 0;
      face = a == "face";
    } else if (key == "property") {
      w >> a;
      if (a == "list") {
        w >> a >> b;
        const std::uint64_t n = ply_type_bytes(a), i = ply_type_bytes(b);
        if (n == 0 || i == 0) return 0;
        per += n + (face ? 3 * i : 0);
      } else {
        const std::uint64_t n = ply_type_bytes(a);
        if (n == 0) return 0;
        per += n;
      }
    }
  }
  close();
  return total;
}

/// A PLY file's header must end (assimp 5.2's PLY reader loops forever on a header cut off
/// before `end_header`), and a binary file must hold at least what its header announces (cut
/// short, assimp read past its data and reported garbage indices): checked on the file's first
/// bytes and its size before assimp sees it.
void check_ply_header(const std::string& path) {
  constexpr std::size_t kMaxHeader = std::size_t{1} << 20;  // far more than any real header
  std::ifstream in(path, std::ios::binary);
  std::string head(kMaxHeader, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  if (head.rfind("ply\n", 0) != 0 && head.rfind("ply\r", 0) != 0) return;  // not a PLY file
  const std::size_t end = head.find("end_header");
  if (end == std::string::npos) {
    fail(path, head.size() < kMaxHeader ? "PLY header has no end_header line (a truncated file?)"
                                        : "PLY header has no end_header line in its first 1 MiB");
  }
  const std::string header = head.substr(0, end);
  if (header.find("format binary_") == std::string::npos) return;  // ASCII: assimp reports a short file itself
  const std::size_t body = head.find('\n', end);
  if (body == std::string::npos) return;
  std::error_code ec;
  const std::uint64_t size = std::filesystem::file_size(path, ec);
  const std::uint64_t need = ply_min_body_bytes(header);
  if (!ec && size - (body + 1) < need)
    fail(path, "truncated: its PLY header announces at least " + std::to_string(need) + " bytes of data, the file has " +
                   std::to_string(size - (body + 1)));
}

}  // namespace

Mesh load_mesh(const std::string& path) {
  // Checked up front: assimp reports a missing file and an unreadable one alike.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) {
    throw InvalidInput("cannot open '" + path + "': no such file");
  }
  if (std::filesystem::is_directory(status)) {
    throw InvalidInput("cannot open '" + path + "': is a directory");
  }

  check_ply_header(path);

  Assimp::Importer importer;
  // Parse without post-processing first, so bad face indices are reported by this loader (naming
  // mesh and face) before Triangulate or PreTransformVertices could read through them.
  const aiScene* raw = importer.ReadFile(path, 0);
  if (raw == nullptr) {
    fail(path, "not a mesh file or cannot parse it (" + one_line(importer.GetErrorString()) + ")");
  }
  // Some parsers (OBJ) accept any text and return a scene without meshes.
  if (raw->mNumMeshes == 0) fail(path, "the file holds no triangle");
  check_indices(path, *raw);

  // No aiProcess_JoinIdenticalVertices: it costs a hash of every vertex and the builder does not
  // need shared vertices.
  const unsigned flags = aiProcess_Triangulate | aiProcess_PreTransformVertices |
                         aiProcess_ValidateDataStructure | aiProcess_SortByPType;
  const aiScene* scene = importer.ApplyPostProcessing(flags);
  if (scene == nullptr) {
    fail(path, "invalid mesh data (" + one_line(importer.GetErrorString()) + ")");
  }

  // Pass 1: count, so the merged arrays are allocated once.
  std::size_t total_vertices = 0;
  std::size_t total_triangles = 0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh& mesh = *scene->mMeshes[m];
    if (mesh.mVertices == nullptr || mesh.mFaces == nullptr) continue;
    std::size_t tris = 0;
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) tris += mesh.mFaces[f].mNumIndices == 3;
    if (tris == 0) continue;  // points and lines only
    total_vertices += mesh.mNumVertices;
    total_triangles += tris;
  }
  if (total_triangles == 0) fail(path, "the file holds no triangle");
  if (total_vertices > std::numeric_limits<std::uint32_t>::max()) {
    fail(path, "more than 2^32-1 vertices");
  }

  Mesh out;
  out.vertices.resize(total_vertices * 3);
  out.indices.resize(total_triangles * 3);
  float* vdst = out.vertices.data();
  std::uint32_t* idst = out.indices.data();
  std::uint32_t base = 0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh& mesh = *scene->mMeshes[m];
    if (mesh.mVertices == nullptr || mesh.mFaces == nullptr) continue;
    bool has_triangle = false;
    for (unsigned f = 0; f < mesh.mNumFaces && !has_triangle; ++f) {
      has_triangle = mesh.mFaces[f].mNumIndices == 3;
    }
    if (!has_triangle) continue;  // same rule as pass 1, so the counts match

    const unsigned nv = mesh.mNumVertices;
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      if (face.mNumIndices != 3) continue;
      // Checked again after post-processing: a wrong index here would become an out-of-bounds
      // read in the builder.
      check_face_indices(path, mesh, m, f);
      *idst++ = base + face.mIndices[0];
      *idst++ = base + face.mIndices[1];
      *idst++ = base + face.mIndices[2];
    }
    for (unsigned v = 0; v < nv; ++v) {
      *vdst++ = mesh.mVertices[v].x;
      *vdst++ = mesh.mVertices[v].y;
      *vdst++ = mesh.mVertices[v].z;
    }
    base += nv;
  }
  return out;
}

}  // namespace hlbvh
