// The errors of the file readers and writers, in one form: "cannot <verb> 'path': why".
#pragma once

#include <string>

#include "hlbvh/errors.hpp"

namespace hlbvh::io {

/// Throws InvalidInput: the mesh file at `path` cannot be loaded, for the reason `what`.
[[noreturn]] inline void fail_load(const std::string& path, const std::string& what) {
  throw InvalidInput("cannot load '" + path + "': " + what);
}

/// Throws InvalidInput when `path` holds a NUL byte: the file functions stop there, so "a\0b"
/// would name the file "a". `verb` says what could not be done ("open", "write").
inline void reject_nul_path(const std::string& path, const char* verb) {
  const std::size_t nul = path.find('\0');
  if (nul != std::string::npos)
    throw InvalidInput(std::string("cannot ") + verb + " '" + path.substr(0, nul) + "...': the path holds a NUL byte");
}

}  // namespace hlbvh::io
