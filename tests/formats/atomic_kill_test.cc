// Atomic writes survive SIGKILL mid-write: the target name holds either the previous complete file or the
// new complete file, never a partial one.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <thread>
#include <vector>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/model_file.h"
#include "formats/sha256.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

// Writes generation `g` of a large HDF5 file: every value equals g, so a reader can tell a complete file.
void WriteGeneration(const std::string& path, int g) {
  AtomicFile out(path);
  h5::File file = h5::File::Create(out.temp_path(), path);
  std::vector<float> values(4 * 1000 * 1000, static_cast<float>(g));  // 16 MB
  file.WriteFloat32("/data/values", values.data(), {static_cast<std::int64_t>(values.size())});
  file.WriteInt32Scalar("/data/generation", g);
  file.Close();
  out.Commit();
}

// Reads the file fully; fails the test when it is not one complete generation.
void ExpectCompleteGeneration(const std::string& path) {
  const h5::File file = h5::File::OpenRead(path);
  const std::int64_t g = file.ReadIntScalar("/data/generation");
  const std::vector<float> values = file.ReadFloat32("/data/values");
  ASSERT_EQ(values.size(), 4u * 1000 * 1000);
  for (float v : values) ASSERT_EQ(v, static_cast<float>(g));
}

// Forks a child that writes generations in a loop and kills it after `delay`.
void KillWriterAfter(std::chrono::milliseconds delay, const std::function<void(int)>& write) {
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    for (int g = 1;; ++g) write(g);
    ::_exit(0);  // not reached
  }
  std::this_thread::sleep_for(delay);
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
}

TEST(AtomicWriteKill, TargetIsAlwaysACompleteHdf5File) {
  const std::string dir = testing::TempDir("kill-h5");
  const std::string path = dir + "/big.h5";
  // Kill at many points of the write cycle, with and without a previous file under the name.
  for (int trial = 0; trial < 12; ++trial) {
    if (trial % 3 == 0) std::filesystem::remove(path);
    KillWriterAfter(std::chrono::milliseconds(7 + 23 * trial), [&](int g) { WriteGeneration(path, g); });
    if (std::filesystem::exists(path)) {
      ExpectCompleteGeneration(path);
    }
  }
}

TEST(AtomicWriteKill, TargetIsAlwaysACompleteByteFile) {
  const std::string dir = testing::TempDir("kill-bytes");
  const std::string path = dir + "/big.bin";
  auto write = [&](int g) {
    WriteFileAtomically(path, std::string(20 * 1000 * 1000, static_cast<char>('a' + g % 26)));
  };
  for (int trial = 0; trial < 10; ++trial) {
    KillWriterAfter(std::chrono::milliseconds(5 + 17 * trial), write);
    if (!std::filesystem::exists(path)) continue;
    const std::string bytes = ReadFileBytes(path);
    ASSERT_EQ(bytes.size(), 20u * 1000 * 1000);
    ASSERT_EQ(bytes.find_first_not_of(bytes[0]), std::string::npos);
  }
}

int CountTemporaries(const std::string& dir) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    n += entry.path().filename().string().find(".tmp-") != std::string::npos;
  }
  return n;
}

// A killed writer leaves its temporary file; the next write of the same target removes it. The kill is
// sent when the temporary file is seen (timing alone misses on a loaded machine).
TEST(AtomicWriteKill, NextWriteRemovesTheKilledWritersTemporaryFile) {
  const std::string dir = testing::TempDir("kill-leftover");
  const std::string path = dir + "/cache-entry.bin";
  int leftovers = 0;
  for (int trial = 0; trial < 20 && leftovers == 0; ++trial) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      for (int g = 1;; ++g) WriteFileAtomically(path, std::string(20 * 1000 * 1000, static_cast<char>('a' + g % 26)));
    }
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (CountTemporaries(dir) == 0 && std::chrono::steady_clock::now() < give_up) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
    leftovers = CountTemporaries(dir);
  }
  ASSERT_GT(leftovers, 0) << "no kill landed mid-write: the check below would mean nothing";
  WriteFileAtomically(path, "complete");
  EXPECT_EQ(CountTemporaries(dir), 0);
  EXPECT_EQ(ReadFileBytes(path), "complete");
}

// A model of 20,000 vertices and 20 components per block (about 15 MB): long enough to be killed mid-write.
ModelFile BigModel() {
  const int n = 20000, k = 20;
  auto block = [&](float scale) {
    PcaBlock b;
    b.mean = Eigen::VectorXf::Constant(3 * n, 0.5f);
    // Orthonormal columns: disjoint supports of constant value.
    b.basis = Eigen::MatrixXf::Zero(3 * n, k);
    const int rows_per_column = 3 * n / k;
    for (int c = 0; c < k; ++c) {
      b.basis.block(c * rows_per_column, c, rows_per_column, 1).setConstant(1.f / std::sqrt(float(rows_per_column)));
    }
    b.variance = Eigen::VectorXf::LinSpaced(k, 100 * scale, scale);
    b.points.resize(3, n);
    for (int v = 0; v < n; ++v) b.points.col(v) = Eigen::Vector3f(float(v % 200), float(v / 200), 0);
    b.cells.resize(3, n - 2);
    for (int t = 0; t < n - 2; ++t) b.cells.col(t) = Eigen::Vector3i(t, t + 1, t + 2);
    return b;
  };
  ModelFile model;
  model.shape = block(1);
  model.color = block(0.01f);
  return model;
}

TEST(AtomicWriteKill, TargetIsAlwaysAValidModelFile) {
  const std::string dir = testing::TempDir("kill-model");
  const std::string path = dir + "/model.h5";
  const ModelFile model = BigModel();
  // The kill times follow the time one write takes here (a Debug build or a loaded machine writes more
  // slowly): from a third of one write to about two and a half writes, so that kills land mid-write and
  // after complete writes alike.
  const auto start = std::chrono::steady_clock::now();
  WriteModelFile(model, dir + "/timing.h5");
  const double write_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::filesystem::remove(dir + "/timing.h5");
  int found = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const auto delay = std::chrono::milliseconds(1 + static_cast<int>(write_ms * (0.3 + 0.3 * trial)));
    KillWriterAfter(delay, [&](int) { WriteModelFile(model, path); });
    if (!std::filesystem::exists(path)) continue;
    ++found;
    EXPECT_NO_THROW(ValidateModelFile(path)) << "trial " << trial;
  }
  // The kills must have hit after at least one complete write for the check above to mean anything.
  EXPECT_GT(found, 0);
}

}  // namespace
}  // namespace mm
