// Small file helpers shared by the CLI and, later, the node.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>

namespace selfview {

/// Any file-level failure; the message names the file.
class FileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Writes `content` to `path` atomically: a temporary file beside the target
/// (found through any symbolic links, which stay links), flushed and fsync'ed
/// with the target's mode (a new file: 0666 & ~umask), renamed over it, then
/// the directory fsync'ed. Temporaries that a crashed writer of this target
/// left are removed first (one writer per file). On any failure the
/// temporary is removed and the old file, if any, is untouched.
void write_file_atomic(const std::string& path, const std::string& content);

namespace detail {
/// Test seam of write_file_atomic: called with the temporary's path once it
/// is written and synced, just before the rename; an exception it throws is
/// a failed write. An empty function (the default) does nothing.
void set_before_rename_hook(std::function<void(const std::string& tmp)> hook);
}  // namespace detail

}  // namespace selfview
