// Small file helpers shared by the CLI and, later, the node.
#pragma once

#include <stdexcept>
#include <string>

namespace selfview {

/// Any file-level failure; the message names the file.
class FileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Writes `content` to `path` atomically: a temporary file in the same
/// directory, flushed and fsync'ed, then renamed over the target. On any
/// failure the temporary is removed and the old file, if any, is untouched.
void write_file_atomic(const std::string& path, const std::string& content);

}  // namespace selfview
