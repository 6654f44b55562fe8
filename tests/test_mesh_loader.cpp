// load_mesh through assimp: the shipped bunny, small files of several formats, and bad files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <assimp/DefaultLogger.hpp>
#include <assimp/LogStream.hpp>
#include <assimp/Logger.hpp>

#include "hlbvh/errors.hpp"
#include "hlbvh/mesh_io.hpp"
#include "support/shipped_scene.hpp"

namespace {

namespace fs = std::filesystem;

class MeshLoader : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("hlbvh_mesh_loader_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& content) const {
    const std::string p = (dir_ / name).string();
    std::ofstream(p, std::ios::binary) << content;
    return p;
  }
  fs::path dir_;
};

void expect_indices_in_range(const hlbvh::Mesh& m) {
  for (std::size_t i = 0; i < m.indices.size(); ++i) {
    ASSERT_LT(m.indices[i], m.num_vertices()) << "index " << i;
  }
}

// Total area of the mesh's triangles.
double area(const hlbvh::Mesh& m) {
  double total = 0;
  for (std::size_t t = 0; t < m.num_triangles(); ++t) {
    const float* a = &m.vertices[3 * m.indices[3 * t]];
    const float* b = &m.vertices[3 * m.indices[3 * t + 1]];
    const float* c = &m.vertices[3 * m.indices[3 * t + 2]];
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                         u[0] * v[1] - u[1] * v[0]};
    total += 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  }
  return total;
}

template <typename F>
std::string invalid_input_message(F&& f) {
  try {
    f();
  } catch (const hlbvh::InvalidInput& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InvalidInput, got: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected InvalidInput, nothing was thrown";
  return {};
}

bool one_line(const std::string& s) { return s.find('\n') == std::string::npos && !s.empty(); }

TEST_F(MeshLoader, ShippedBunny) {
  const hlbvh::Mesh m = hlbvh::load_mesh(hlbvh::test::shipped_scene("bunny.ply"));
  EXPECT_EQ(m.num_triangles(), 69666u);
  EXPECT_EQ(m.num_vertices(), 34835u);
  expect_indices_in_range(m);
  for (float v : m.vertices) ASSERT_TRUE(std::isfinite(v));
  const hlbvh::TriangleMeshView view = m.view();
  EXPECT_EQ(view.triangle_count(), 69666u);
  EXPECT_EQ(view.indices, m.indices.data());
}

TEST_F(MeshLoader, ObjTriangle) {
  const hlbvh::Mesh m = hlbvh::load_mesh(write("t.obj", "v 0 0 0\nv 2 0 0\nv 0 3 0\nf 1 2 3\n"));
  ASSERT_EQ(m.num_triangles(), 1u);
  ASSERT_EQ(m.num_vertices(), 3u);
  EXPECT_EQ(m.vertices, (std::vector<float>{0, 0, 0, 2, 0, 0, 0, 3, 0}));
  EXPECT_DOUBLE_EQ(area(m), 3.0);
}

TEST_F(MeshLoader, ObjQuadBecomesTwoTriangles) {
  const hlbvh::Mesh m =
      hlbvh::load_mesh(write("q.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"));
  EXPECT_EQ(m.num_triangles(), 2u);
  expect_indices_in_range(m);
  EXPECT_NEAR(area(m), 1.0, 1e-12);
}

TEST_F(MeshLoader, ObjLinesAndPointsAreSkipped) {
  const hlbvh::Mesh m = hlbvh::load_mesh(
      write("mix.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 3\nl 1 4\np 4\n"));
  EXPECT_EQ(m.num_triangles(), 1u);
  expect_indices_in_range(m);
  EXPECT_NEAR(area(m), 0.5, 1e-12);
}

TEST_F(MeshLoader, ObjSeveralObjectsAreMerged) {
  const hlbvh::Mesh m =
      hlbvh::load_mesh(write("two.obj",
                             "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
                             "o b\nv 0 0 1\nv 2 0 1\nv 2 2 1\nv 0 2 1\nf 4 5 6 7\n"));
  EXPECT_EQ(m.num_triangles(), 3u);
  expect_indices_in_range(m);
  EXPECT_NEAR(area(m), 0.5 + 4.0, 1e-12);
}

TEST_F(MeshLoader, AsciiStl) {
  const std::string facet =
      "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\n"
      "endfacet\n";
  const hlbvh::Mesh m =
      hlbvh::load_mesh(write("a.stl", "solid s\n" + facet + facet + "endsolid s\n"));
  EXPECT_EQ(m.num_triangles(), 2u);
  expect_indices_in_range(m);
  EXPECT_NEAR(area(m), 1.0, 1e-12);
}

TEST_F(MeshLoader, BinaryStl) {
  std::string s(80, ' ');
  s.replace(0, 6, "binary");
  const std::uint32_t count = 3;
  s.append(reinterpret_cast<const char*>(&count), 4);
  for (std::uint32_t t = 0; t < count; ++t) {
    const float z = static_cast<float>(t);
    const float f[12] = {0, 0, 1, 0, 0, z, 4, 0, z, 0, 1, z};  // normal, then 3 vertices
    s.append(reinterpret_cast<const char*>(f), sizeof f);
    s.append(2, '\0');  // attribute byte count
  }
  const hlbvh::Mesh m = hlbvh::load_mesh(write("b.stl", s));
  EXPECT_EQ(m.num_triangles(), 3u);
  expect_indices_in_range(m);
  EXPECT_NEAR(area(m), 3 * 2.0, 1e-12);
}

TEST_F(MeshLoader, AsciiPlyWithQuad) {
  const hlbvh::Mesh m = hlbvh::load_mesh(
      write("p.ply",
            "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
            "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
            "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 7\n4 0 1 2 3\n3 0 1 4\n"));
  EXPECT_EQ(m.num_triangles(), 3u);
  expect_indices_in_range(m);
  EXPECT_NEAR(area(m), 1.0 + 3.5, 1e-12);
}

TEST_F(MeshLoader, GltfNodeTransformsAreApplied) {
  // One triangle mesh used by two nodes, the second moved by +10 in x.
  const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const std::uint16_t i[4] = {0, 1, 2, 0};
  std::string bin(reinterpret_cast<const char*>(v), sizeof v);
  bin.append(reinterpret_cast<const char*>(i), sizeof i);
  write("tri.bin", bin);
  const hlbvh::Mesh m = hlbvh::load_mesh(write("two.gltf", R"({
    "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
    "nodes": [{"mesh": 0}, {"mesh": 0, "translation": [10, 0, 0]}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
    "buffers": [{"uri": "tri.bin", "byteLength": 44}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                    {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
    "accessors": [
      {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
       "min": [0, 0, 0], "max": [1, 1, 0]},
      {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]})"));
  ASSERT_EQ(m.num_triangles(), 2u);
  expect_indices_in_range(m);
  float max_x = -1;
  for (std::size_t k = 0; k < m.num_vertices(); ++k) max_x = std::max(max_x, m.vertices[3 * k]);
  EXPECT_EQ(max_x, 11.0f);
  EXPECT_NEAR(area(m), 1.0, 1e-12);
}

TEST_F(MeshLoader, MissingFile) {
  const std::string p = (dir_ / "nope.ply").string();
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p); });
  EXPECT_EQ(msg, "cannot open '" + p + "': no such file");
}

TEST_F(MeshLoader, TextFileIsNotAMesh) {
  for (const char* name : {"notes.txt", "notes.obj", "notes.ply", "notes.stl"}) {
    const std::string p = write(name, "hello\nthis is not a mesh at all\n");
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p); });
    EXPECT_TRUE(one_line(msg)) << name << ": " << msg;
    EXPECT_NE(msg.find(p), std::string::npos) << msg;
  }
}

TEST_F(MeshLoader, EmptyFileAndDirectory) {
  const std::string p = write("empty.obj", "");
  EXPECT_TRUE(one_line(invalid_input_message([&] { (void)hlbvh::load_mesh(p); })));
  EXPECT_THROW((void)hlbvh::load_mesh(dir_.string()), hlbvh::InvalidInput);
}

TEST_F(MeshLoader, NoTriangles) {
  const std::string p = write("lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\np 1\n");
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p); });
  EXPECT_NE(msg.find("no triangle"), std::string::npos) << msg;
}

TEST_F(MeshLoader, ObjIndexOutOfRangeIsAnError) {
  for (const char* face : {"f 1 2 99\n", "f 1 2 -9\n", "f 0 1 2\n"}) {
    const std::string p = write("bad.obj", std::string("v 0 0 0\nv 1 0 0\nv 0 1 0\n") + face);
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p); });
    EXPECT_TRUE(one_line(msg)) << face << ": " << msg;
    EXPECT_NE(msg.find("bad.obj"), std::string::npos) << msg;
  }
}

// assimp's PLY reader never returns on a header cut off before end_header; the loader stops
// such files first. Cuts at several places of a real header, ASCII and binary.
TEST_F(MeshLoader, PlyWithTruncatedHeaderIsAnErrorNotAHang) {
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment made by hand\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n";
  for (std::size_t cut : {std::size_t{4}, std::size_t{20}, std::size_t{60}, header.size()}) {
    const std::string p = write("cut.ply", header.substr(0, cut));
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p); });
    EXPECT_NE(msg.find("end_header"), std::string::npos) << cut << ": " << msg;
    EXPECT_NE(msg.find(p), std::string::npos) << msg;
  }
}

// A binary PLY cut short inside its data: assimp read past the end and reported garbage
// indices; the header's counts give the bytes it needs, checked first.
TEST_F(MeshLoader, BinaryPlyCutInsideItsDataIsTruncated) {
  std::string file =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::size_t header = file.size();
  const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  file.append(reinterpret_cast<const char*>(v), sizeof v);
  file.push_back(3);
  const std::int32_t f[3] = {0, 1, 2};
  file.append(reinterpret_cast<const char*>(f), sizeof f);
  EXPECT_EQ(hlbvh::load_mesh(write("full.ply", file)).num_triangles(), 1u);
  for (std::size_t body : {std::size_t{0}, std::size_t{20}, std::size_t{36}, std::size_t{48}}) {
    const std::string p = write("short.ply", file.substr(0, header + body));
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p); });
    EXPECT_NE(msg.find("truncated"), std::string::npos) << body << ": " << msg;
  }
}

// The PLY body is walked as the header describes it before assimp reads it, which padded a
// short ASCII body with copies of earlier values (a 160-byte file loaded as a million
// triangles) and allocated whatever a binary list's count said.
std::string ply_header(const std::string& format, int vertices, int faces, const std::string& face_props,
                       const std::string& comment = "") {
  return "ply\nformat " + format + " 1.0\n" + comment + "element vertex " + std::to_string(vertices) +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face " + std::to_string(faces) + "\n" +
         face_props + "end_header\n";
}
const std::string kFaceList = "property list uchar int vertex_indices\n";

// Four vertices and two faces, each face a uchar count and three ints; with `texcoords`, an
// empty second list after each face's indices.
std::string binary_quad_body(bool texcoords = false) {
  std::string b;
  const float v[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0};
  b.append(reinterpret_cast<const char*>(v), sizeof v);
  const std::int32_t faces[2][3] = {{0, 1, 2}, {1, 3, 2}};
  for (const auto& f : faces) {
    b.push_back(3);
    b.append(reinterpret_cast<const char*>(f), sizeof f);
    if (texcoords) b.push_back(0);
  }
  return b;
}

TEST_F(MeshLoader, AsciiPlyShorterThanItsHeaderIsTruncated) {
  const std::string body = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n";
  EXPECT_EQ(hlbvh::load_mesh(write("ok.ply", ply_header("ascii", 4, 2, kFaceList) + body)).num_triangles(), 2u);
  // One face fewer than announced: assimp loaded a third triangle, a copy of the second.
  std::string msg = invalid_input_message(
      [&] { (void)hlbvh::load_mesh(write("short.ply", ply_header("ascii", 4, 3, kFaceList) + body)); });
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  EXPECT_NE(msg.find("2 of the 3 'face'"), std::string::npos) << msg;
  // Counts far beyond the body fail at once, without a walk (or assimp's minutes and gigabytes).
  msg = invalid_input_message(
      [&] { (void)hlbvh::load_mesh(write("huge.ply", ply_header("ascii", 300000000, 1, kFaceList) + body)); });
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  EXPECT_TRUE(one_line(msg)) << msg;
  // A list length that is not a count.
  msg = invalid_input_message([&] {
    (void)hlbvh::load_mesh(write("neg.ply", ply_header("ascii", 4, 2, kFaceList) + "0 0 0\n1 0 0\n0 1 0\n1 1 0\n-3 0 1 2\n3 1 3 2\n"));
  });
  EXPECT_NE(msg.find("not a count"), std::string::npos) << msg;
}

TEST_F(MeshLoader, BinaryPlyListLengthsAreCheckedAgainstTheFile) {
  const std::string head = ply_header("binary_little_endian", 4, 2, kFaceList);
  EXPECT_EQ(hlbvh::load_mesh(write("ok.ply", head + binary_quad_body())).num_triangles(), 2u);
  // A length of 2^31 - 1 in a 100-byte file: assimp allocated 16 GB before it gave up.
  const std::string wide = ply_header("binary_little_endian", 4, 1, "property list int int vertex_indices\n");
  std::string body = binary_quad_body().substr(0, 48);
  const std::int32_t face[4] = {0x7fffffff, 0, 1, 2};
  body.append(reinterpret_cast<const char*>(face), sizeof face);
  std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(write("long.ply", wide + body)); });
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  // A negative length.
  body = binary_quad_body().substr(0, 48);
  const std::int32_t negative[4] = {-5, 0, 1, 2};
  body.append(reinterpret_cast<const char*>(negative), sizeof negative);
  msg = invalid_input_message([&] { (void)hlbvh::load_mesh(write("neg.ply", wide + body)); });
  EXPECT_NE(msg.find("negative list length"), std::string::npos) << msg;
  // A second list per face (texture coordinates, empty here) is data, not missing indices.
  const std::string two_lists =
      ply_header("binary_little_endian", 4, 2, kFaceList + "property list uchar float texcoord\n");
  EXPECT_EQ(hlbvh::load_mesh(write("uv.ply", two_lists + binary_quad_body(true))).num_triangles(), 2u);
}

TEST_F(MeshLoader, PlyHeaderEndsOnlyAtAnEndHeaderLine) {
  // "end_header" inside a comment does not end the header: the truncated body is still found.
  const std::string head =
      ply_header("binary_little_endian", 4, 2, kFaceList, "comment end_header inside a comment\n");
  EXPECT_EQ(hlbvh::load_mesh(write("ok.ply", head + binary_quad_body())).num_triangles(), 2u);
  const std::string msg =
      invalid_input_message([&] { (void)hlbvh::load_mesh(write("cut.ply", head + binary_quad_body().substr(0, 60))); });
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
}

TEST_F(MeshLoader, PlyVertexWithoutZIsAnError) {
  const std::string p = write("xy.ply",
                              "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                              "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                              "0 0\n1 0\n0 1\n3 0 1 2\n");
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p); });
  EXPECT_NE(msg.find("no 'z' property"), std::string::npos) << msg;
}

TEST_F(MeshLoader, PlyHeaderVariantsThatAssimpReads) {
  const std::string body = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n";
  std::string head = ply_header("ascii", 4, 2, kFaceList);
  // The magic in either case, with anything after it on its line, is still checked.
  for (const std::string magic : {"PLY", "ply  "}) {
    const std::string short_file = magic + ply_header("ascii", 4, 3, kFaceList).substr(3) + body;
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(write("m.ply", short_file)); });
    EXPECT_NE(msg.find("truncated"), std::string::npos) << "'" << magic << "': " << msg;
  }
  // Lines that end in a lone \r (old Mac files).
  std::string cr = head + body;
  std::replace(cr.begin(), cr.end(), '\n', '\r');
  EXPECT_EQ(hlbvh::load_mesh(write("cr.ply", cr)).num_triangles(), 2u);
  // An element without properties (count 1), and a double64 coordinate.
  std::string extra = head;
  extra.insert(extra.find("end_header"), "element material 1\n");
  EXPECT_EQ(hlbvh::load_mesh(write("material.ply", extra + body)).num_triangles(), 2u);
  std::string d64 = head;
  d64.replace(d64.find("property float z"), 16, "property double64 z");
  EXPECT_EQ(hlbvh::load_mesh(write("d64.ply", d64 + body)).num_triangles(), 2u);
  // But 4e8 instances of nothing, which assimp took 9 GB and half a minute to make, are an error.
  std::string empty_elements = head;
  empty_elements.insert(empty_elements.find("end_header"), "element material 400000000\n");
  const std::string msg =
      invalid_input_message([&] { (void)hlbvh::load_mesh(write("many.ply", empty_elements + body)); });
  EXPECT_NE(msg.find("without properties"), std::string::npos) << msg;
}

// Header lines split as assimp splits them: an element after a \f or a \0 is one assimp reads
// (and makes 4e7 instances of), so the check must see it too. Materials, which a BVH never
// reads, are bounded as well (200K took assimp 1.1 GB), and the format must be the second line.
TEST_F(MeshLoader, PlyHeaderIsReadAsAssimpReadsIt) {
  const std::string body = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n";
  const std::string head = ply_header("ascii", 4, 2, kFaceList);
  for (const char sep : {'\f', '\0'}) {
    std::string hidden = head;
    hidden.insert(hidden.find("end_header"), std::string("obj_info x") + sep + "element material 40000000\n");
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(write("h.ply", hidden + body)); });
    EXPECT_NE(msg.find("materials or elements without properties"), std::string::npos) << int(sep) << ": " << msg;
  }
  std::string materials = head;
  materials.insert(materials.find("end_header"), "element material 200000\nproperty uchar ambient_red\n");
  std::string many(200000 * 2, ' ');
  for (std::size_t k = 0; k < 200000; ++k) many[2 * k] = '1';
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(write("mat.ply", materials + body + many)); });
  EXPECT_NE(msg.find("materials"), std::string::npos) << msg;
  std::string late_format = head;
  late_format.insert(4, "comment first\n");
  EXPECT_NE(invalid_input_message([&] { (void)hlbvh::load_mesh(write("f.ply", late_format + body)); }).find("format"),
            std::string::npos);
  // A blank line in a header of lone CRs, which assimp's reader ran past the buffer on.
  std::string cr = head + body;
  std::replace(cr.begin(), cr.end(), '\n', '\r');
  cr.insert(cr.find("element vertex"), "\r");
  EXPECT_NE(invalid_input_message([&] { (void)hlbvh::load_mesh(write("crcr.ply", cr)); }).find("empty line"),
            std::string::npos);
}

// An application's own assimp logging keeps working: a stream it attaches to the logger that
// a load installed gets assimp's messages, and under a logger of its own the reader's
// warnings still reach Mesh::warnings, also after it is killed and made again (perhaps at the
// same address).
TEST_F(MeshLoader, AnApplicationsAssimpLoggingKeepsWorking) {
  struct Counter : Assimp::LogStream {
    explicit Counter(std::atomic<int>* n) : count(n) {}
    void write(const char*) override { ++*count; }
    std::atomic<int>* count;
  };
  const std::string noisy =
      write("quad.stl", "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                        "vertex 1 1 0\nendloop\nendfacet\nendsolid t\n");
  const unsigned kWarnings = Assimp::Logger::Warn | Assimp::Logger::Err;
  Assimp::DefaultLogger::kill();  // the null logger, whatever the tests before left
  (void)hlbvh::load_mesh(noisy);
  ASSERT_FALSE(Assimp::DefaultLogger::isNullLogger());
  std::atomic<int> seen{0};
  ASSERT_TRUE(Assimp::DefaultLogger::get()->attachStream(new Counter(&seen), kWarnings));
  EXPECT_FALSE(hlbvh::load_mesh(noisy).warnings.empty());
  EXPECT_GT(seen.load(), 0);

  for (int round = 0; round < 2; ++round) {
    Assimp::DefaultLogger::create("", Assimp::Logger::NORMAL, 0);
    std::atomic<int> app{0};
    Assimp::DefaultLogger::get()->attachStream(new Counter(&app), kWarnings);
    EXPECT_FALSE(hlbvh::load_mesh(noisy).warnings.empty()) << round;
    EXPECT_GT(app.load(), 0) << round;
    Assimp::DefaultLogger::kill();
  }
}

TEST_F(MeshLoader, TruncationNamesHowManyElementsTheFileHolds) {
  // 4 vertices announced, 3 and a half present: the message counts the whole ones.
  const std::string head = ply_header("binary_little_endian", 4, 2, kFaceList);
  const std::string msg = invalid_input_message(
      [&] { (void)hlbvh::load_mesh(write("cut.ply", head + binary_quad_body().substr(0, 42))); });
  EXPECT_NE(msg.find("ends after 3 of the 4 'vertex'"), std::string::npos) << msg;
}

// Loads on several threads at once, each with its own messages: the reader's warnings went
// through assimp's process-wide logger, which per-load setup and teardown raced on.
TEST_F(MeshLoader, ConcurrentLoadsKeepTheirOwnWarnings) {
  const std::string clean = write("t.obj", "v 0 0 0\nv 2 0 0\nv 0 3 0\nf 1 2 3\n");
  const std::string noisy =
      write("quad.stl", "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                        "vertex 1 1 0\nendloop\nendfacet\nendsolid t\n");
  std::atomic<int> wrong{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int k = 0; k < 250; ++k) {
        const bool warn = (t + k) % 2 == 0;
        const hlbvh::Mesh m = hlbvh::load_mesh(warn ? noisy : clean);
        if (m.num_triangles() != 1 || m.warnings.empty() != !warn) ++wrong;
      }
    });
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(wrong.load(), 0);
}

// What assimp's readers drop with only a log message (a glTF face with an out-of-range index,
// an STL facet's fourth vertex) is reported in Mesh::warnings; a clean file has none.
TEST_F(MeshLoader, FacesTheReaderDropsAreReported) {
  EXPECT_TRUE(hlbvh::load_mesh(hlbvh::test::shipped_scene("bunny.ply")).warnings.empty());
  const hlbvh::Mesh stl = hlbvh::load_mesh(
      write("quad.stl", "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                        "vertex 1 1 0\nendloop\nendfacet\nendsolid t\n"));
  EXPECT_EQ(stl.num_triangles(), 1u);
  ASSERT_FALSE(stl.warnings.empty());
  EXPECT_NE(stl.warnings[0].find("more than 3 vertices"), std::string::npos) << stl.warnings[0];
  // 4 vertices, faces (0, 1, 7) and (1, 3, 2): the first is dropped by the glTF reader.
  const std::string gltf = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":4}]}],
    "buffers":[{"byteLength":72,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAACAPwAAgD8AAAAAAAAAAAEAAAAHAAAAAQAAAAMAAAACAAAA"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":24}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5125,"count":6,"type":"SCALAR"}]})";
  const hlbvh::Mesh g = hlbvh::load_mesh(write("drop.gltf", gltf));
  EXPECT_EQ(g.num_triangles(), 1u);
  ASSERT_FALSE(g.warnings.empty());
  EXPECT_NE(g.warnings[0].find("dropped"), std::string::npos) << g.warnings[0];
}

TEST_F(MeshLoader, APathWithANulByteIsAnError) {
  const std::string p = write("t.obj", "v 0 0 0\nv 2 0 0\nv 0 3 0\nf 1 2 3\n");
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p + std::string(1, '\0') + "x"); });
  EXPECT_NE(msg.find("NUL"), std::string::npos) << msg;
}

TEST_F(MeshLoader, PlyIndexOutOfRangeNamesMeshAndFace) {
  const std::string p =
      write("bad.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
            "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 7\n");
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_mesh(p); });
  EXPECT_NE(msg.find("mesh 0"), std::string::npos) << msg;
  EXPECT_NE(msg.find("face 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("out of range"), std::string::npos) << msg;
}

}  // namespace
