#include "selfview/io.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string_view>
#include <vector>

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace selfview {

namespace {

std::function<void(const std::string&)>& before_rename_hook() {
  static std::function<void(const std::string&)> h;
  return h;
}

std::string dir_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

/// The file a path names, through any chain of symbolic links (the links
/// themselves are kept: the content goes to their target).
std::string resolve_links(const std::string& path) {
  std::string p = path;
  for (int hops = 0; hops < 40; ++hops) {
    struct stat st {};
    if (::lstat(p.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return p;
    std::vector<char> buf(static_cast<size_t>(st.st_size > 0 ? st.st_size : 255) + 1);
    const ssize_t n = ::readlink(p.c_str(), buf.data(), buf.size() - 1);
    if (n < 0) throw FileError(path + ": cannot read the link " + p + ": " + std::strerror(errno));
    const std::string target(buf.data(), static_cast<size_t>(n));
    p = (!target.empty() && target[0] == '/') ? target : dir_of(p) + "/" + target;
  }
  throw FileError(path + ": too many levels of symbolic links");
}

/// The process's umask, without changing it (umask() would, for every thread).
mode_t current_umask() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("Umask:", 0) == 0) return static_cast<mode_t>(std::stoul(line.substr(6), nullptr, 8));
  return 022;
}

/// Removes `<name>.tmp.XXXXXX` in `dir`: what a writer of this target that
/// died between mkstemp and rename left.
void remove_stale_temporaries(const std::string& dir, const std::string& name) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  const std::string prefix = name + ".tmp.";
  while (const dirent* e = ::readdir(d)) {
    const std::string_view n(e->d_name);
    if (n.size() == prefix.size() + 6 && n.substr(0, prefix.size()) == prefix)
      ::unlink((dir + "/" + std::string(n)).c_str());
  }
  ::closedir(d);
}

}  // namespace

void detail::set_before_rename_hook(std::function<void(const std::string& tmp)> hook) {
  before_rename_hook() = std::move(hook);
}

void write_file_atomic(const std::string& path, const std::string& content) {
  if (path.empty()) throw FileError("write: empty output path");
  const std::string target = resolve_links(path);
  const std::string dir = dir_of(target), name = target.substr(target.find_last_of('/') + 1);
  // An existing file keeps its mode; a new one gets what open() would give it.
  struct stat st {};
  const mode_t mode = ::stat(target.c_str(), &st) == 0 ? (st.st_mode & 07777) : (0666 & ~current_umask());
  remove_stale_temporaries(dir, name);

  std::string tmpl = target + ".tmp.XXXXXX";
  std::vector<char> tmp(tmpl.begin(), tmpl.end());
  tmp.push_back('\0');
  const int fd = ::mkstemp(tmp.data());
  if (fd < 0) throw FileError(path + ": cannot create a temporary file beside it: " + std::strerror(errno));
  bool open_fd = true;
  auto fail = [&](const std::string& what, int err) {
    if (open_fd) ::close(fd);
    ::unlink(tmp.data());
    throw FileError(path + ": " + what + (err ? std::string(": ") + std::strerror(err) : std::string()));
  };
  size_t done = 0;
  while (done < content.size()) {
    const ssize_t w = ::write(fd, content.data() + done, content.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      fail("write failed", errno);
    }
    done += size_t(w);
  }
  if (::fchmod(fd, mode) != 0) fail("chmod failed", errno);
  if (::fsync(fd) != 0) fail("fsync failed", errno);
  open_fd = false;
  if (::close(fd) != 0) fail("close failed", errno);
  try {
    if (before_rename_hook()) before_rename_hook()(tmp.data());
  } catch (const std::exception& e) {
    fail(e.what(), 0);
  }
  if (std::rename(tmp.data(), target.c_str()) != 0) fail("rename failed", errno);
  // The rename is durable only once the directory is.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0 || ::fsync(dfd) != 0) {
    const int err = errno;
    if (dfd >= 0) ::close(dfd);
    throw FileError(path + ": written, but syncing its directory failed: " + std::strerror(err));
  }
  ::close(dfd);
}

}  // namespace selfview
