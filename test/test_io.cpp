// write_file_atomic: a failed write keeps the old file and leaves no
// temporary behind (read-only directory, full file system, a failure just
// before the rename); a symlinked target keeps its link; the target's mode
// is kept; temporaries a crashed writer left are removed.
//
// The read-only and full cases mount a small tmpfs and need the privilege to
// do so (root, as in CI's container); without it they are skipped, saying so.
#include <gtest/gtest.h>

#include <sys/mount.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "selfview/io.h"

namespace selfview {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void put(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

/// Files in `dir` other than `keep`.
std::vector<std::string> others(const fs::path& dir, const std::string& keep) {
  std::vector<std::string> v;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename() != keep) v.push_back(e.path().filename().string());
  return v;
}

class AtomicWrite : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("selfview_test_io_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    detail::set_before_rename_hook({});
    if (mounted_) ::umount(mnt_.c_str());
    fs::remove_all(dir_);
  }
  /// A tmpfs of `bytes` at dir_/mnt; false when mounting is not permitted.
  bool mount_tmpfs(size_t bytes) {
    mnt_ = (dir_ / "mnt").string();
    fs::create_directories(mnt_);
    const std::string opt = "size=" + std::to_string(bytes);
    mounted_ = ::mount("tmpfs", mnt_.c_str(), "tmpfs", 0, opt.c_str()) == 0;
    return mounted_;
  }
  fs::path dir_;
  std::string mnt_;
  bool mounted_ = false;
};

TEST_F(AtomicWrite, WritesAndReplaces) {
  const fs::path f = dir_ / "a.yaml";
  write_file_atomic(f.string(), "one\n");
  EXPECT_EQ(slurp(f), "one\n");
  write_file_atomic(f.string(), "two\n");
  EXPECT_EQ(slurp(f), "two\n");
  EXPECT_TRUE(others(dir_, "a.yaml").empty());
}

TEST_F(AtomicWrite, SymlinkedTargetKeepsItsLink) {
  fs::create_directories(dir_ / "real");
  const fs::path target = dir_ / "real" / "hand_eye.yaml", link = dir_ / "hand_eye.yaml";
  put(target, "old\n");
  fs::create_symlink("real/hand_eye.yaml", link);
  write_file_atomic(link.string(), "new\n");
  EXPECT_TRUE(fs::is_symlink(link)) << "the link was replaced by a file";
  EXPECT_EQ(slurp(target), "new\n") << "the link's target got the content";
  EXPECT_TRUE(others(dir_ / "real", "hand_eye.yaml").empty());
}

TEST_F(AtomicWrite, KeepsTheTargetsMode) {
  const fs::path f = dir_ / "secret.yaml";
  put(f, "old\n");
  fs::permissions(f, fs::perms::owner_read | fs::perms::owner_write);
  write_file_atomic(f.string(), "new\n");
  struct stat st {};
  ASSERT_EQ(::stat(f.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0600u);
}

TEST_F(AtomicWrite, RemovesTemporariesACrashedWriterLeft) {
  const fs::path f = dir_ / "a.yaml";
  put(f, "old\n");
  put(dir_ / "a.yaml.tmp.Ab12Cd", "half a fi");
  put(dir_ / "b.yaml.tmp.Ab12Cd", "another file's");
  write_file_atomic(f.string(), "new\n");
  EXPECT_FALSE(fs::exists(dir_ / "a.yaml.tmp.Ab12Cd"));
  EXPECT_TRUE(fs::exists(dir_ / "b.yaml.tmp.Ab12Cd")) << "only this target's temporaries are removed";
}

TEST_F(AtomicWrite, FailureBeforeTheRenameKeepsTheOldFile) {
  const fs::path f = dir_ / "a.yaml";
  put(f, "old\n");
  std::string seen;
  detail::set_before_rename_hook([&](const std::string& tmp) {
    seen = tmp;
    throw FileError("injected");
  });
  EXPECT_THROW(write_file_atomic(f.string(), "new\n"), FileError);
  EXPECT_FALSE(seen.empty()) << "the hook ran";
  EXPECT_EQ(slurp(f), "old\n");
  EXPECT_TRUE(others(dir_, "a.yaml").empty()) << "a temporary was left behind";
}

TEST_F(AtomicWrite, ReadOnlyDirectoryKeepsTheOldFile) {
  if (!mount_tmpfs(1 << 16)) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
  const fs::path f = fs::path(mnt_) / "a.yaml";
  put(f, "old\n");
  ASSERT_EQ(::mount("tmpfs", mnt_.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, nullptr), 0);
  try {
    write_file_atomic(f.string(), "new\n");
    ADD_FAILURE() << "wrote into a read-only file system";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find(f.string()), std::string::npos) << "names the file: " << e.what();
  }
  EXPECT_EQ(slurp(f), "old\n");
  EXPECT_TRUE(others(mnt_, "a.yaml").empty());
}

TEST_F(AtomicWrite, FullFileSystemKeepsTheOldFile) {
  if (!mount_tmpfs(1 << 16)) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
  const fs::path f = fs::path(mnt_) / "a.yaml";
  put(f, "old\n");
  const std::string big(1 << 17, 'x');  // twice the file system
  EXPECT_THROW(write_file_atomic(f.string(), big), FileError);
  EXPECT_EQ(slurp(f), "old\n");
  EXPECT_TRUE(others(mnt_, "a.yaml").empty());
}

}  // namespace
}  // namespace selfview
