// What an atomic write may replace (regular files, and the regular file a link names; never a FIFO, a
// device node, a directory or a dangling link), standard output as "-", unique temporary names, and the
// removal of temporary files a killed writer left.
#include "formats/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "formats/error.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const std::string& path) { return ReadFileBytes(path); }

TEST(AtomicFileTest, RefusesFifosDirectoriesAndDanglingLinksBeforeWriting) {
  const std::string dir = testing::TempDir("atomic-special");
  ASSERT_EQ(::mkfifo((dir + "/fifo").c_str(), 0644), 0);
  fs::create_directory(dir + "/folder");
  fs::create_symlink(dir + "/nowhere", dir + "/dangling");
  fs::create_directory_symlink(dir + "/folder", dir + "/to-folder");
  for (const auto& [name, found] : std::vector<std::pair<std::string, std::string>>{
           {"fifo", "a FIFO"}, {"folder", "a directory"}, {"dangling", "dangling"}, {"to-folder", "a directory"}}) {
    testing::ExpectFormatError([&] { WriteFileAtomically(dir + "/" + name, "data"); }, dir + "/" + name, "output",
                               found);
  }
  EXPECT_EQ(fs::status(dir + "/fifo").type(), fs::file_type::fifo);
  EXPECT_TRUE(fs::is_symlink(dir + "/dangling"));
  EXPECT_FALSE(fs::exists(dir + "/nowhere"));
  // Nothing else was created.
  int entries = 0;
  for (const auto& entry : fs::directory_iterator(dir)) entries += entry.exists() || fs::is_symlink(entry.path());
  EXPECT_EQ(entries, 4);
}

// A device node made for the test (root only); otherwise /dev/null itself, which is refused before any
// temporary file is made next to it.
TEST(AtomicFileTest, RefusesDeviceNodes) {
  const std::string dir = testing::TempDir("atomic-device");
  std::string device = dir + "/null";
  if (::mknod(device.c_str(), S_IFCHR | 0666, makedev(1, 3)) != 0) device = "/dev/null";
  testing::ExpectFormatError([&] { WriteFileAtomically(device, "data"); }, device, "output", "a device node");
  struct stat st {};
  ASSERT_EQ(::stat(device.c_str(), &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  testing::ExpectFormatError([&] { CheckOutputWritable(device); }, device, "output", "a device node");
}

TEST(AtomicFileTest, FollowsALinkToARegularFileAndKeepsTheLink) {
  const std::string dir = testing::TempDir("atomic-link");
  fs::create_directory(dir + "/real");
  WriteFileAtomically(dir + "/real/file.txt", "old");
  fs::create_symlink("real/file.txt", dir + "/link.txt");
  WriteFileAtomically(dir + "/link.txt", "new");
  EXPECT_TRUE(fs::is_symlink(dir + "/link.txt"));
  EXPECT_EQ(Slurp(dir + "/real/file.txt"), "new");
  EXPECT_EQ(Slurp(dir + "/link.txt"), "new");
}

TEST(AtomicFileTest, DashWritesToStandardOutput) {
  const std::string dir = testing::TempDir("atomic-stdout");
  const std::string captured = dir + "/stdout.bin";
  std::fflush(stdout);
  const int saved = ::dup(STDOUT_FILENO);
  std::FILE* sink = std::fopen(captured.c_str(), "wb");
  ASSERT_NE(sink, nullptr);
  ::dup2(::fileno(sink), STDOUT_FILENO);
  const std::string bytes("binary\0data\n", 12);
  WriteFileAtomically("-", bytes);
  std::fflush(stdout);
  ::dup2(saved, STDOUT_FILENO);
  ::close(saved);
  std::fclose(sink);
  EXPECT_EQ(Slurp(captured), bytes);
  EXPECT_FALSE(fs::exists(dir + "/-"));
}

TEST(AtomicFileTest, TemporaryNamesAreUniqueAndNameHostAndProcess) {
  const std::string dir = testing::TempDir("atomic-names");
  const AtomicFile a(dir + "/out.h5"), b(dir + "/out.h5");
  EXPECT_NE(a.temp_path(), b.temp_path());
  EXPECT_NE(a.temp_path().find("/out.h5.tmp-"), std::string::npos);
  EXPECT_NE(a.temp_path().find("-" + std::to_string(::getpid()) + "-"), std::string::npos) << a.temp_path();
}

TEST(AtomicFileTest, RemovesTemporariesOfDeadWritersOnly) {
  const std::string dir = testing::TempDir("atomic-stale");
  const std::string target = dir + "/model.h5";
  // This host's prefix, from a temporary name of our own: "<target>.tmp-<host>-".
  std::string prefix;
  {
    const AtomicFile probe(target);
    const std::string own = probe.temp_path();
    prefix = own.substr(0, own.find("-" + std::to_string(::getpid()) + "-") + 1);
  }
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(0);
  ::waitpid(child, nullptr, 0);  // `child` is now a process id nobody runs
  const std::string dead = prefix + std::to_string(child) + "-Ab12Cd";
  const std::string alive = prefix + std::to_string(::getppid()) + "-Ef34Gh";
  const std::string other_host = target + ".tmp-otherhost-" + std::to_string(child) + "-Ij56Kl";
  const std::string other_target =
      dir + "/other.h5.tmp-" + prefix.substr(prefix.rfind(".tmp-") + 5) + std::to_string(child) + "-Mn78Op";
  for (const std::string& p : {dead, alive, other_host, other_target}) std::ofstream(p) << "partial";
  WriteFileAtomically(target, "complete");
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(alive));
  EXPECT_TRUE(fs::exists(other_host));    // maybe a writer on another node of a shared file system
  EXPECT_TRUE(fs::exists(other_target));  // cleaned when other.h5 is written
  EXPECT_EQ(Slurp(target), "complete");
}

TEST(AtomicFileTest, CheckOutputWritableFailsEarlyAndLeavesNothing) {
  testing::ExpectFormatError([] { CheckOutputWritable("/proc/mm-test.h5"); }, "/proc/mm-test.h5", "output", "");
  const std::string dir = testing::TempDir("atomic-check");
  CheckOutputWritable(dir + "/later.h5");
  EXPECT_TRUE(fs::is_empty(dir));
}

}  // namespace
}  // namespace mm
