// The hlbvh command-line tool, run as a separate process.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include "support/shipped_scene.hpp"

namespace {

namespace fs = std::filesystem;

struct Result {
  int code = -1;
  std::string out;
  std::string err;
};

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

const std::string kBunny = hlbvh::test::shipped_scene("bunny.ply");

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
#ifndef HLBVH_CLI_PATH
    GTEST_SKIP() << "the hlbvh CLI is not built (HLBVH_CLI_PATH undefined)";
#endif
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("hlbvh_cli_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }

  // Runs `hlbvh ARGS` (ARGS already quoted as needed), capturing stdout, stderr and exit code.
  Result run(const std::string& args) const {
    Result r;
#ifdef HLBVH_CLI_PATH
    const fs::path out = dir_ / "stdout.txt";
    const fs::path err = dir_ / "stderr.txt";
    const std::string cmd = quoted(HLBVH_CLI_PATH) + " " + args + " >" + quoted(out.string()) +
                            " 2>" + quoted(err.string());
    const int status = std::system(cmd.c_str());
    r.out = slurp(out);
    r.err = slurp(err);
    // A crash shows up as a signal (or the shell's 128+signal); both fail the caller's checks.
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 1000 + WTERMSIG(status);
#else
    (void)args;
#endif
    return r;
  }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& content) const {
    std::ofstream(path(name), std::ios::binary) << content;
    return path(name);
  }

  fs::path dir_;
};

// One line on stderr, "hlbvh: error: ...", and a clean non-zero exit (no crash, no trace).
void expect_one_error_line(const Result& r, int code) {
  EXPECT_EQ(r.code, code) << r.err;
  EXPECT_EQ(r.err.rfind("hlbvh: error: ", 0), 0u) << r.err;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.back(), '\n');
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "more than one line: " << r.err;
}

TEST_F(Cli, Version) {
  const Result r = run("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out.rfind("hlbvh ", 0), 0u) << r.out;
}

TEST_F(Cli, BuildJson) {
  const Result r = run("build " + quoted(kBunny) + " --json --repeat 3");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);  // exactly one object, nothing else
  ASSERT_TRUE(j.is_object());
  for (const char* key :
       {"mesh", "triangles", "excluded", "builder", "backend", "threads", "repeat", "build_ms",
        "stages_ms", "mtris_per_s", "sah_cost", "nodes", "leaves", "max_depth",
        "leaf_size_histogram", "clusters", "morton_collision_rate", "peak_bytes"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["triangles"], 69666);
  EXPECT_EQ(j["excluded"], 0);
  EXPECT_EQ(j["builder"], "hlbvh");
  EXPECT_EQ(j["repeat"], 3);
  EXPECT_GT(j["nodes"].get<long>(), 0);
  EXPECT_GT(j["sah_cost"].get<double>(), 0.0);
  EXPECT_GT(j["build_ms"].get<double>(), 0.0);
  EXPECT_GT(j["peak_bytes"].get<long>(), 0);
  ASSERT_TRUE(j["stages_ms"].is_object());
  EXPECT_FALSE(j["stages_ms"].empty());
  // A binary tree: nodes = 2 * leaves - 1; the histogram counts every leaf and every triangle.
  EXPECT_EQ(j["nodes"].get<long>(), 2 * j["leaves"].get<long>() - 1);
  long leaves = 0, prims = 0;
  for (const auto& [size, count] : j["leaf_size_histogram"].items()) {
    leaves += count.get<long>();
    prims += std::stol(size) * count.get<long>();
  }
  EXPECT_EQ(leaves, j["leaves"].get<long>());
  EXPECT_EQ(prims, 69666);
}

TEST_F(Cli, BuildTable) {
  const Result r = run("build " + quoted(kBunny) + " --max-leaf-size 4");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* text : {"69,666", "SAH cost", "build ms", "Mtris/s", "peak bytes", "nodes"}) {
    EXPECT_NE(r.out.find(text), std::string::npos) << text << " missing in\n" << r.out;
  }
}

TEST_F(Cli, SweepBuilderOnSmallMesh) {
  const std::string mesh =
      write("grid.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nv 1 1 0\nv 2 1 0\n"
                        "f 1 2 5 4\nf 2 3 6 5\n");
  const Result r = run("build " + quoted(mesh) + " --builder sweep --json --max-leaf-size 1");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["builder"], "sweep");
  EXPECT_EQ(j["triangles"], 4);
  EXPECT_EQ(j["leaves"], 4);
  EXPECT_EQ(j["nodes"], 7);
}

TEST_F(Cli, BuildSaveValidate) {
  const std::string out = path("bunny.bvh");
  const Result b = run("build " + quoted(kBunny) + " --out " + quoted(out));
  ASSERT_EQ(b.code, 0) << b.err;
  ASSERT_TRUE(fs::exists(out));
  const Result v = run("validate " + quoted(out) + " " + quoted(kBunny));
  EXPECT_EQ(v.code, 0) << v.out << v.err;
  EXPECT_EQ(v.out, "valid\n");

  // The same tree against another mesh is not valid.
  const std::string other = write("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  const Result w = run("validate " + quoted(out) + " " + quoted(other));
  EXPECT_NE(w.code, 0);
  EXPECT_EQ(w.out.rfind("invalid: ", 0), 0u) << w.out;
}

TEST_F(Cli, ValidateRejectsCorruptFile) {
  const std::string out = path("tri.bvh");
  const std::string mesh = write("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  ASSERT_EQ(run("build " + quoted(mesh) + " --builder sweep --out " + quoted(out)).code, 0);
  ASSERT_EQ(run("validate " + quoted(out) + " " + quoted(mesh)).out, "valid\n");
  std::ofstream(out, std::ios::binary | std::ios::app) << "x";  // one trailing byte
  expect_one_error_line(run("validate " + quoted(out) + " " + quoted(mesh)), 1);
  fs::resize_file(out, 20);
  expect_one_error_line(run("validate " + quoted(out) + " " + quoted(mesh)), 1);
}

TEST_F(Cli, MissingMesh) {
  const Result r = run("build " + quoted(path("missing.ply")));
  expect_one_error_line(r, 1);
  EXPECT_NE(r.err.find("missing.ply"), std::string::npos) << r.err;
  expect_one_error_line(run("validate " + quoted(path("missing.bvh")) + " " + quoted(kBunny)), 1);
}

TEST_F(Cli, NotAMesh) {
  const std::string p = write("notes.txt", "these are notes, not a mesh\n");
  const Result r = run("build " + quoted(p) + " --json");
  expect_one_error_line(r, 1);
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST_F(Cli, UsageErrors) {
  expect_one_error_line(run(""), 2);
  expect_one_error_line(run("frobnicate"), 2);
  expect_one_error_line(run("build"), 2);
  expect_one_error_line(run("build " + quoted(kBunny) + " --no-such-flag"), 2);
  expect_one_error_line(run("build " + quoted(kBunny) + " --preset turbo"), 2);
  expect_one_error_line(run("build " + quoted(kBunny) + " --builder magic"), 2);
  expect_one_error_line(run("build " + quoted(kBunny) + " --repeat 0"), 2);
  expect_one_error_line(run("build " + quoted(kBunny) + " --threads many"), 2);
  expect_one_error_line(run("validate only_one_arg.bvh"), 2);
  // An empty output path saved nothing and said nothing; a camera without a direction wrote a
  // blank image.
  expect_one_error_line(run("build " + quoted(kBunny) + " --out ''"), 2);
  const Result tile = run("build " + quoted(kBunny) + " --tile 0");  // hidden: still named
  expect_one_error_line(tile, 2);
  EXPECT_NE(tile.err.find("--tile must be"), std::string::npos) << tile.err;
  expect_one_error_line(run("render " + quoted(kBunny) + " --out ''"), 2);
  expect_one_error_line(run("render " + quoted(kBunny) + " --out " + quoted(path("r.png")) +
                            " --width 8 --height 8 --eye 1,2,3 --look 1,2,3"),
                        2);
  // Values the library rejects are usage errors too, named by the option.
  const Result r = run("build " + quoted(kBunny) + " --sah-bins 100");
  expect_one_error_line(r, 2);
  EXPECT_NE(r.err.find("sah_bins"), std::string::npos) << r.err;
}

}  // namespace
