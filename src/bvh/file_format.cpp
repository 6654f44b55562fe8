// The binary BVH file, format v1 (docs/FORMAT.md): a 48-byte little-endian header, the nodes as
// they are in memory, then prim_order as u32.
#include <bit>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "hlbvh/errors.hpp"
#include "hlbvh/file.hpp"
#include "io/file_errors.hpp"

namespace hlbvh {

namespace {

constexpr std::size_t kHeaderBytes = 48;
constexpr std::uint32_t kNodeBytes = sizeof(Node);
static_assert(kNodeBytes == 32 && sizeof(Node) % 4 == 0, "a node is eight 4-byte words");

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

std::string errno_text() { return std::strerror(errno); }

// Little-endian scalar encoding, independent of the host's byte order.
template <typename T>
void put_le(unsigned char* dst, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i) dst[i] = static_cast<unsigned char>(v >> (8 * i));
}

template <typename T>
T get_le(const unsigned char* src) {
  T v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<T>(src[i]) << (8 * i);
  return v;
}

// The payload is a run of 4-byte words (floats and u32); on a big-endian host each word is
// swapped, on a little-endian one the memory is written as is.
void swap_words_if_big_endian(void* data, std::size_t words) {
  if constexpr (std::endian::native == std::endian::big) {
    auto* w = static_cast<std::uint32_t*>(data);
    for (std::size_t i = 0; i < words; ++i) {
      const std::uint32_t x = w[i];
      w[i] = (x >> 24) | ((x >> 8) & 0xff00u) | ((x << 8) & 0xff0000u) | (x << 24);
    }
  } else {
    (void)data;
    (void)words;
  }
}

void write_words(std::FILE* f, const void* data, std::size_t words, const std::string& path) {
  if (words == 0) return;
  if constexpr (std::endian::native == std::endian::big) {
    std::vector<std::uint32_t> copy(words);
    std::memcpy(copy.data(), data, words * 4);
    swap_words_if_big_endian(copy.data(), words);
    if (std::fwrite(copy.data(), 4, words, f) != words) {
      throw Error("cannot write '" + path + "': " + errno_text());
    }
  } else {
    if (std::fwrite(data, 4, words, f) != words) {
      throw Error("cannot write '" + path + "': " + errno_text());
    }
  }
}

// Returns a*b+c, or false when it does not fit in 64 bits.
bool mul_add(std::uint64_t a, std::uint64_t b, std::uint64_t c, std::uint64_t& out) {
  if (b != 0 && a > (std::numeric_limits<std::uint64_t>::max() - c) / b) return false;
  out = a * b + c;
  return true;
}

/// The tree layout of docs/FORMAT.md, which the queries rely on without checking: nodes in
/// depth-first preorder from the root (every node visited once, at its own index, so every link
/// is in range and every walk ends), leaves tiling prim_order in that order, and primitive
/// indices below the input count. A corrupt file otherwise sends a query out of bounds or into
/// a loop. One pass over the nodes. Not validate()'s walk: that one keeps a byte per input
/// primitive, a count a hostile header sets (up to 2^64), and needs the primitives' boxes.
void check_layout(const Bvh& bvh, std::uint64_t input_primitives, const std::string& where) {
  auto bad = [&](const std::string& what) { throw InvalidInput(where + " is not a valid BVH: " + what); };
  const std::size_t n = bvh.nodes.size();
  if (n == 0) {
    if (!bvh.prim_order.empty()) bad("no nodes but " + std::to_string(bvh.prim_order.size()) + " primitives");
    return;
  }
  std::vector<std::uint32_t> pending{0};
  std::size_t visited = 0;
  std::uint64_t next_slot = 0;
  while (!pending.empty()) {
    const std::uint32_t i = pending.back();
    pending.pop_back();
    if (i != visited) bad("node " + std::to_string(i) + " is not where a depth-first walk reaches it");
    ++visited;
    const Node& node = bvh.nodes[i];
    if (is_leaf(node)) {
      const std::uint32_t count = leaf_count(node);
      if (count == 0) bad("leaf " + std::to_string(i) + " holds no primitive");
      if (leaf_first(node) != next_slot) bad("leaf " + std::to_string(i) + " does not start where the previous one ended");
      next_slot += count;
      if (next_slot > bvh.prim_order.size()) bad("leaf " + std::to_string(i) + " runs past prim_order");
    } else {
      if (node.a != i + 1 || node.b <= node.a || node.b >= n)
        bad("inner node " + std::to_string(i) + " has children " + std::to_string(node.a) + " and " +
            std::to_string(node.b) + " (left must be the next node, right after it)");
      pending.push_back(node.b);
      pending.push_back(node.a);
    }
  }
  if (visited != n) bad(std::to_string(n - visited) + " nodes are not reached from the root");
  if (next_slot != bvh.prim_order.size())
    bad("the leaves cover " + std::to_string(next_slot) + " of " + std::to_string(bvh.prim_order.size()) +
        " primitive slots");
  for (std::size_t k = 0; k < bvh.prim_order.size(); ++k)
    if (bvh.prim_order[k] >= input_primitives)
      bad("prim_order[" + std::to_string(k) + "] = " + std::to_string(bvh.prim_order[k]) + " but the input had " +
          std::to_string(input_primitives) + " primitives");
}

}  // namespace

void save_bvh(const Bvh& bvh, const std::string& path) {
  io::reject_nul_path(path, "write");
  File f(std::fopen(path.c_str(), "wb"));
  if (!f) throw Error("cannot write '" + path + "': " + errno_text());

  unsigned char header[kHeaderBytes] = {};
  std::memcpy(header, kFileMagic, 8);
  put_le<std::uint32_t>(header + 8, kFileVersion);
  put_le<std::uint32_t>(header + 12, kNodeBytes);
  put_le<std::uint64_t>(header + 16, bvh.nodes.size());
  put_le<std::uint64_t>(header + 24, bvh.prim_order.size());
  put_le<std::uint64_t>(header + 32, bvh.input_primitives);
  put_le<std::uint32_t>(header + 40, bvh.max_leaf_size);
  put_le<std::uint32_t>(header + 44, 0);  // reserved
  if (std::fwrite(header, 1, kHeaderBytes, f.get()) != kHeaderBytes) {
    throw Error("cannot write '" + path + "': " + errno_text());
  }
  write_words(f.get(), bvh.nodes.data(), bvh.nodes.size() * (kNodeBytes / 4), path);
  write_words(f.get(), bvh.prim_order.data(), bvh.prim_order.size(), path);
  // fclose flushes: a full disk shows up here, not in fwrite.
  if (std::fclose(f.release()) != 0) throw Error("cannot write '" + path + "': " + errno_text());
}

Bvh load_bvh(const std::string& path) {
  io::reject_nul_path(path, "open");
  const std::string where = "'" + path + "'";
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) {
    throw InvalidInput("cannot open " + where + ": no such file");
  }
  if (!std::filesystem::is_regular_file(status)) {
    throw InvalidInput("cannot open " + where + ": not a regular file");
  }
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) throw InvalidInput("cannot open " + where + ": " + ec.message());

  File f(std::fopen(path.c_str(), "rb"));
  if (!f) throw InvalidInput("cannot open " + where + ": " + errno_text());

  unsigned char header[kHeaderBytes];
  if (file_size < kHeaderBytes || std::fread(header, 1, kHeaderBytes, f.get()) != kHeaderBytes) {
    throw InvalidInput(where + " is not an hlbvh BVH file (shorter than the 48-byte header)");
  }
  if (std::memcmp(header, kFileMagic, 8) != 0) {
    throw InvalidInput(where + " is not an hlbvh BVH file (bad magic)");
  }
  const auto version = get_le<std::uint32_t>(header + 8);
  if (version != kFileVersion) {
    throw InvalidInput(where + " has BVH file format version " + std::to_string(version) +
                       "; this build reads version " + std::to_string(kFileVersion));
  }
  const auto node_bytes = get_le<std::uint32_t>(header + 12);
  if (node_bytes != kNodeBytes) {
    throw InvalidInput(where + " has " + std::to_string(node_bytes) + "-byte nodes; expected " +
                       std::to_string(kNodeBytes));
  }
  const auto num_nodes = get_le<std::uint64_t>(header + 16);
  const auto num_prims = get_le<std::uint64_t>(header + 24);
  const auto input_primitives = get_le<std::uint64_t>(header + 32);
  const auto max_leaf_size = get_le<std::uint32_t>(header + 40);
  // header + 44 is reserved: written as 0, ignored on reading.

  // Sizes from a hostile header may overflow 64 bits; such a file cannot match any real size.
  std::uint64_t expected = 0;
  std::uint64_t nodes_end = 0;
  const bool fits = mul_add(num_nodes, kNodeBytes, kHeaderBytes, nodes_end) &&
                    mul_add(num_prims, 4, nodes_end, expected);
  if (!fits || expected > file_size) {
    throw InvalidInput(where + " is truncated: the header announces " + std::to_string(num_nodes) +
                       " nodes and " + std::to_string(num_prims) + " primitives" +
                       (fits ? " (" + std::to_string(expected) + " bytes)" : std::string()) +
                       " but the file has " + std::to_string(file_size) + " bytes");
  }
  if (expected < file_size) {
    throw InvalidInput(where + " has " + std::to_string(file_size - expected) +
                       " bytes after the end of the BVH data");
  }
  // Node indices and prim_order slots are u32 in the node format.
  if (num_nodes > std::numeric_limits<std::uint32_t>::max() ||
      num_prims > std::numeric_limits<std::uint32_t>::max()) {
    throw InvalidInput(where + " holds more nodes or primitives than 32-bit indices can address");
  }

  Bvh bvh;
  bvh.nodes.resize(static_cast<std::size_t>(num_nodes));
  bvh.prim_order.resize(static_cast<std::size_t>(num_prims));
  if (std::fread(bvh.nodes.data(), kNodeBytes, bvh.nodes.size(), f.get()) != bvh.nodes.size() ||
      std::fread(bvh.prim_order.data(), 4, bvh.prim_order.size(), f.get()) !=
          bvh.prim_order.size()) {
    throw InvalidInput("cannot read " + where + ": " +
                       (std::ferror(f.get()) ? errno_text() : "file shorter than expected"));
  }
  swap_words_if_big_endian(bvh.nodes.data(), bvh.nodes.size() * (kNodeBytes / 4));
  swap_words_if_big_endian(bvh.prim_order.data(), bvh.prim_order.size());
  check_layout(bvh, input_primitives, where);
  bvh.max_leaf_size = max_leaf_size;
  bvh.input_primitives = static_cast<std::size_t>(input_primitives);
  bvh.stats.input_primitives = bvh.input_primitives;
  return bvh;
}

}  // namespace hlbvh
