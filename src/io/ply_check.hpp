// A PLY file checked against its own header before assimp reads it. assimp 5.2's PLY reader
// trusts the header: it never returns on one cut off before `end_header`, pads an ASCII body
// that holds fewer elements than announced with copies of earlier values, reads past the end
// of a short binary body, and allocates whatever a list's count says (gigabytes for a 61-byte
// file). The check walks the body as the header describes it, reading only the list counts,
// so none of that reaches assimp.
#pragma once

#include <string>

namespace hlbvh::io {

/// Throws InvalidInput ("cannot load 'path': ...", one line) when `path` is a PLY file whose
/// header has no end_header line, declares an unknown type or a vertex element without x, y
/// and z, or whose body does not hold every element the header announces (a list count that
/// is negative or reaches past the end of the file included). Does nothing for other files.
void check_ply(const std::string& path);

}  // namespace hlbvh::io
