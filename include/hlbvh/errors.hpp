// Exceptions thrown by the library. Every failure is one of these, with a message a user can act on.
#pragma once

#include <stdexcept>
#include <string>

namespace hlbvh {

/// Base of all hlbvh errors.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The input cannot be built as given (index out of range, wrong sizes, unreadable file).
class InvalidInput : public Error {
 public:
  using Error::Error;
};

/// An option has a value that cannot be honoured.
class InvalidOption : public Error {
 public:
  using Error::Error;
};

/// A memory allocation for the build failed.
class OutOfMemory : public Error {
 public:
  using Error::Error;
};

}  // namespace hlbvh
