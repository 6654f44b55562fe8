// The BVH file format v1: exact bytes on disk and rejection of every malformed file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "hlbvh/errors.hpp"
#include "hlbvh/file.hpp"

namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<unsigned char>;

class FileFormat : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("hlbvh_file_format_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

Bytes read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), {});
}

void write_bytes(const std::string& path, const Bytes& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

void put_u32(Bytes& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i)));
}
void put_u64(Bytes& b, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i)));
}
void put_f32(Bytes& b, float f) {
  std::uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(b, v);
}
void set_u32(Bytes& b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<unsigned char>(v >> (8 * i));
}
void set_u64(Bytes& b, std::size_t at, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) b[at + i] = static_cast<unsigned char>(v >> (8 * i));
}

hlbvh::Node node(float x0, float y0, float z0, float x1, float y1, float z1, std::uint32_t a,
                 std::uint32_t b) {
  return hlbvh::Node{{x0, y0, z0}, {x1, y1, z1}, a, b};
}

// Root over two leaves: slots [0, 2) and [2, 3) of prim_order.
hlbvh::Bvh small_bvh() {
  hlbvh::Bvh bvh;
  bvh.nodes = {node(-1, -2, -3, 4, 5, 6, 1, 2),
               node(-1, -2, -3, 0.5f, 5, 6, 0, hlbvh::kLeafFlag | 2),
               node(1, -2, -3, 4, 5, 1e30f, 2, hlbvh::kLeafFlag | 1)};
  bvh.prim_order = {2, 0, 1};
  bvh.max_leaf_size = 4;
  bvh.input_primitives = 5;  // two of them excluded
  return bvh;
}

// The file the format documentation describes, assembled field by field.
Bytes expected_file(const hlbvh::Bvh& bvh) {
  Bytes b;
  for (char c : std::string("HLBVHBIN")) b.push_back(static_cast<unsigned char>(c));
  put_u32(b, 1);
  put_u32(b, 32);
  put_u64(b, bvh.nodes.size());
  put_u64(b, bvh.prim_order.size());
  put_u64(b, bvh.input_primitives);
  put_u32(b, bvh.max_leaf_size);
  put_u32(b, 0);
  for (const hlbvh::Node& n : bvh.nodes) {
    for (float f : n.lo) put_f32(b, f);
    for (float f : n.hi) put_f32(b, f);
    put_u32(b, n.a);
    put_u32(b, n.b);
  }
  for (std::uint32_t p : bvh.prim_order) put_u32(b, p);
  return b;
}

// The message of the InvalidInput that `f` throws; fails the test when it throws nothing else.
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

TEST_F(FileFormat, WritesTheDocumentedBytes) {
  const hlbvh::Bvh bvh = small_bvh();
  hlbvh::save_bvh(bvh, path("a.bvh"));
  const Bytes bytes = read_bytes(path("a.bvh"));
  EXPECT_EQ(bytes.size(), 48u + 3 * 32 + 3 * 4);
  EXPECT_EQ(bytes, expected_file(bvh));
}

TEST_F(FileFormat, RoundTripIsExact) {
  const hlbvh::Bvh bvh = small_bvh();
  hlbvh::save_bvh(bvh, path("a.bvh"));
  const hlbvh::Bvh back = hlbvh::load_bvh(path("a.bvh"));
  ASSERT_EQ(back.nodes.size(), bvh.nodes.size());
  EXPECT_EQ(std::memcmp(back.nodes.data(), bvh.nodes.data(), bvh.nodes.size() * 32), 0);
  EXPECT_EQ(back.prim_order, bvh.prim_order);
  EXPECT_EQ(back.max_leaf_size, 4u);
  EXPECT_EQ(back.input_primitives, 5u);
  // Saving what was loaded gives the same file again.
  hlbvh::save_bvh(back, path("b.bvh"));
  EXPECT_EQ(read_bytes(path("b.bvh")), read_bytes(path("a.bvh")));
}

// Queries follow the links without checking them, so a file whose tree breaks the layout
// (docs/FORMAT.md) is rejected when loaded: a right child pointing back at the root sent
// ray_cast into an endless loop, a leaf past prim_order read out of bounds.
TEST_F(FileFormat, RejectsTreesThatBreakTheLayout) {
  const std::vector<std::pair<const char*, void (*)(hlbvh::Bvh&)>> cases = {
      {"right child back at the root", [](hlbvh::Bvh& b) { b.nodes[0].b = 0; }},
      {"left child not the next node", [](hlbvh::Bvh& b) { b.nodes[0].a = 2; }},
      {"right child past the end", [](hlbvh::Bvh& b) { b.nodes[0].b = 7; }},
      {"leaf past prim_order", [](hlbvh::Bvh& b) { b.nodes[2] = node(0, 0, 0, 1, 1, 1, 0x7ffffc17u, hlbvh::kLeafFlag | 8); }},
      {"empty leaf", [](hlbvh::Bvh& b) { b.nodes[2].b = hlbvh::kLeafFlag; }},
      {"leaves overlapping", [](hlbvh::Bvh& b) { b.nodes[2].a = 1; }},
      {"a slot no leaf covers", [](hlbvh::Bvh& b) { b.prim_order.push_back(3); }},
      {"a node no walk reaches", [](hlbvh::Bvh& b) { b.nodes.push_back(b.nodes[2]); }},
      {"a primitive index past the input", [](hlbvh::Bvh& b) { b.prim_order[1] = 5; }},
      {"primitives without nodes", [](hlbvh::Bvh& b) { b.nodes.clear(); }},
  };
  for (const auto& [what, corrupt] : cases) {
    hlbvh::Bvh bvh = small_bvh();
    corrupt(bvh);
    hlbvh::save_bvh(bvh, path("c.bvh"));
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_bvh(path("c.bvh")); });
    EXPECT_NE(msg.find("is not a valid BVH"), std::string::npos) << what << ": " << msg;
  }
  hlbvh::save_bvh(small_bvh(), path("ok.bvh"));
  EXPECT_NO_THROW((void)hlbvh::load_bvh(path("ok.bvh")));
}

// fopen stops at a NUL: "a.bvh\0x" wrote and read "a.bvh".
TEST_F(FileFormat, APathWithANulByteIsAnError) {
  const std::string nul = path("a.bvh") + std::string(1, '\0') + "x";
  EXPECT_THROW(hlbvh::save_bvh(small_bvh(), nul), hlbvh::InvalidInput);
  EXPECT_FALSE(std::filesystem::exists(path("a.bvh")));
  hlbvh::save_bvh(small_bvh(), path("a.bvh"));
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_bvh(nul); });
  EXPECT_NE(msg.find("NUL"), std::string::npos) << msg;
}

TEST_F(FileFormat, EmptyBvhIsJustTheHeader) {
  hlbvh::Bvh empty;
  empty.input_primitives = 7;
  empty.max_leaf_size = 8;
  hlbvh::save_bvh(empty, path("e.bvh"));
  EXPECT_EQ(read_bytes(path("e.bvh")), expected_file(empty));
  EXPECT_EQ(fs::file_size(path("e.bvh")), 48u);
  const hlbvh::Bvh back = hlbvh::load_bvh(path("e.bvh"));
  EXPECT_TRUE(back.empty());
  EXPECT_TRUE(back.prim_order.empty());
  EXPECT_EQ(back.input_primitives, 7u);
}

TEST_F(FileFormat, RejectsBadMagic) {
  Bytes b = expected_file(small_bvh());
  b[0] = 'X';
  write_bytes(path("m.bvh"), b);
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_bvh(path("m.bvh")); });
  EXPECT_NE(msg.find("magic"), std::string::npos) << msg;
  EXPECT_NE(msg.find("m.bvh"), std::string::npos) << msg;
}

TEST_F(FileFormat, RejectsOtherVersion) {
  Bytes b = expected_file(small_bvh());
  set_u32(b, 8, 2);
  write_bytes(path("v.bvh"), b);
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_bvh(path("v.bvh")); });
  EXPECT_NE(msg.find("version 2"), std::string::npos) << msg;
}

TEST_F(FileFormat, RejectsOtherNodeSize) {
  Bytes b = expected_file(small_bvh());
  set_u32(b, 12, 64);
  write_bytes(path("n.bvh"), b);
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_bvh(path("n.bvh")); });
  EXPECT_NE(msg.find("64"), std::string::npos) << msg;
}

TEST_F(FileFormat, RejectsTruncatedFiles) {
  const Bytes full = expected_file(small_bvh());
  // Cut in the last prim_order entry, in a node, in the header, and nothing at all.
  for (std::size_t size :
       {full.size() - 1, std::size_t{48 + 40}, std::size_t{47}, std::size_t{10}, std::size_t{0}}) {
    write_bytes(path("t.bvh"), Bytes(full.begin(), full.begin() + static_cast<long>(size)));
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_bvh(path("t.bvh")); });
    EXPECT_FALSE(msg.empty()) << "size " << size;
    if (size >= 48) EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  }
}

TEST_F(FileFormat, RejectsTrailingBytes) {
  Bytes b = expected_file(small_bvh());
  b.push_back(0);
  write_bytes(path("l.bvh"), b);
  const std::string msg = invalid_input_message([&] { (void)hlbvh::load_bvh(path("l.bvh")); });
  EXPECT_NE(msg.find("1 bytes after"), std::string::npos) << msg;
}

TEST_F(FileFormat, RejectsHostileSizesWithoutAllocating) {
  // Counts whose byte sizes overflow 64 bits, or wrap around to the real file size.
  const Bytes good = expected_file(small_bvh());
  const std::uint64_t wrap = (std::uint64_t{1} << 59);  // 2^59 nodes * 32 bytes = 2^64 = 0
  for (auto [nodes, prims] : {std::pair<std::uint64_t, std::uint64_t>{~0ull, 3},
                              {3, ~0ull},
                              {3 + wrap, 3},
                              {3, 3 + (std::uint64_t{1} << 62)},
                              {~0ull / 32, ~0ull / 4}}) {
    Bytes b = good;
    set_u64(b, 16, nodes);
    set_u64(b, 24, prims);
    write_bytes(path("h.bvh"), b);
    const std::string msg = invalid_input_message([&] { (void)hlbvh::load_bvh(path("h.bvh")); });
    EXPECT_FALSE(msg.empty()) << nodes << " nodes, " << prims << " prims";
  }
}

TEST_F(FileFormat, MissingFile) {
  const std::string msg =
      invalid_input_message([&] { (void)hlbvh::load_bvh(path("does_not_exist.bvh")); });
  EXPECT_NE(msg.find("does_not_exist.bvh"), std::string::npos) << msg;
  EXPECT_NE(msg.find("no such file"), std::string::npos) << msg;
}

TEST_F(FileFormat, DirectoryIsNotAFile) {
  EXPECT_THROW((void)hlbvh::load_bvh(dir_.string()), hlbvh::InvalidInput);
}

TEST_F(FileFormat, SaveIntoMissingDirectoryThrows) {
  EXPECT_THROW(hlbvh::save_bvh(small_bvh(), path("no/such/dir/x.bvh")), hlbvh::Error);
}

}  // namespace
