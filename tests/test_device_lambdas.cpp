// The pipeline's device lambdas (HLBVH_LAMBDA) hold no preprocessor conditions. nvcc compiles a
// lambda twice, for the host and for the device, and a variable used only under
// `#if !defined(__CUDA_ARCH__)` is captured in the host pass alone: the host then has a lambda
// type for which no kernel exists, and its launch silently does nothing (the sort stage's box
// gather once did, found by reading the object code). Nothing at compile time or on a CPU shows
// it, so the rule is checked on the sources: host-only work goes into an HLBVH_HD helper.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct Finding {
  std::string file;
  int line;
};

int line_of(const std::string& text, std::size_t pos) {
  int line = 1;
  for (std::size_t i = 0; i < pos && i < text.size(); ++i) line += text[i] == '\n';
  return line;
}

/// The preprocessor lines inside the bodies of `text`'s HLBVH_LAMBDA lambdas.
std::vector<int> conditions_in_lambdas(const std::string& text) {
  std::vector<int> lines;
  const std::string marker = "HLBVH_LAMBDA";
  for (std::size_t at = text.find(marker); at != std::string::npos; at = text.find(marker, at + marker.size())) {
    const std::size_t open = text.find('{', at);
    if (open == std::string::npos) break;
    int depth = 0;
    std::size_t end = open;
    for (; end < text.size(); ++end) {
      if (text[end] == '{') ++depth;
      if (text[end] == '}' && --depth == 0) break;
    }
    // Every line of the body whose first character past the indentation is '#'.
    std::istringstream body(text.substr(open, end - open));
    std::string l;
    for (int n = line_of(text, open); std::getline(body, l); ++n) {
      const std::size_t first = l.find_first_not_of(" \t");
      if (first != std::string::npos && l[first] == '#') lines.push_back(n);
    }
  }
  return lines;
}

TEST(DeviceLambdas, TheCheckFindsAConditionInsideALambda) {
  const std::string bad = "be.for_each(n, [=] HLBVH_LAMBDA(std::uint32_t k) {\n#if !defined(__CUDA_ARCH__)\n"
                          "  if (k + 1 < n) prefetch(p + k);\n#endif\n  out[k] = p[k];\n});\n";
  EXPECT_EQ(conditions_in_lambdas(bad).size(), 2u);
  const std::string good = "#if X\nint a;\n#endif\nbe.for_each(n, [=] HLBVH_LAMBDA(std::uint32_t k) {\n"
                           "  out[k] = {p[k]};\n});\n";
  EXPECT_TRUE(conditions_in_lambdas(good).empty());
}

TEST(DeviceLambdas, NoPipelineLambdaHoldsAPreprocessorCondition) {
  const std::filesystem::path src = HLBVH_SOURCE_DIR;
  ASSERT_TRUE(std::filesystem::is_directory(src)) << src;
  std::vector<Finding> found;
  int lambdas = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(src)) {
    const auto ext = entry.path().extension();
    if (ext != ".hpp" && ext != ".cuh" && ext != ".cu" && ext != ".cpp") continue;
    std::ifstream in(entry.path());
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string text = ss.str();
    for (std::size_t at = text.find("HLBVH_LAMBDA"); at != std::string::npos; at = text.find("HLBVH_LAMBDA", at + 1))
      ++lambdas;
    for (int line : conditions_in_lambdas(text)) found.push_back({entry.path().string(), line});
  }
  EXPECT_GT(lambdas, 20) << "the pipeline's lambdas were not found: is HLBVH_SOURCE_DIR right?";
  for (const Finding& f : found)
    ADD_FAILURE() << f.file << ":" << f.line << ": a preprocessor line inside an HLBVH_LAMBDA body";
}

}  // namespace
