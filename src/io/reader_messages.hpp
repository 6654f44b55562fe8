// What assimp's readers warn of while a file loads, collected per load: the only word of what
// they leave out (the glTF reader drops faces with out-of-range indices and the STL reader a
// facet's fourth vertex, and both load what is left).
#pragma once

#include <string>
#include <vector>

namespace hlbvh::io {

/// `s` with line breaks made spaces and no trailing spaces: the contract is one line a message.
std::string one_line(std::string s);

/// Collects the warnings and errors that assimp logs on this thread, while it lives, into
/// `sink` (one line each, each once, at most 20). assimp's logger is process-wide: where the
/// application installed none, the first collection installs one of ours for good (it keeps no
/// state shared between threads, so loads run concurrently, and it passes every message to
/// the streams an application attaches to it later, as assimp's own does); where the
/// application has its own, a stream is attached to it once and loads take turns, since
/// assimp's logger formats every message in one shared buffer.
class ReaderMessages {
 public:
  explicit ReaderMessages(std::vector<std::string>* sink);
  ~ReaderMessages();
  ReaderMessages(const ReaderMessages&) = delete;
  ReaderMessages& operator=(const ReaderMessages&) = delete;

 private:
  bool serialised_;
};

}  // namespace hlbvh::io
