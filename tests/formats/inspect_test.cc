// mm-inspect as a user runs it: every sample file is recognised and valid (exit 0); every kind of bad
// input gives exactly one line naming the file and a non-zero exit, never a crash.
#include "formats/inspect.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/track_file.h"
#include "tests/formats/test_util.h"
#include "tests/formats/track_sample.h"

namespace mm {
namespace {

struct CommandRun {
  int exit_code = -1;
  bool crashed = false;
  std::string out, err;
};

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

CommandRun RunInspect(const std::string& args) {
  const std::string dir = testing::TempDir("inspect-run");
  const std::string command =
      std::string(MM_BINARY_DIR) + "/bin/mm-inspect " + args + " >" + dir + "/out 2>" + dir + "/err";
  const int status = std::system(command.c_str());
  CommandRun run;
  run.crashed = WIFSIGNALED(status) || (WIFEXITED(status) && WEXITSTATUS(status) >= 128);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.out = Slurp(dir + "/out");
  run.err = Slurp(dir + "/err");
  return run;
}

int Lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

std::vector<std::string> SampleFiles() {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(std::string(MM_SOURCE_ROOT) + "/data-samples")) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    if (name == "README.md") continue;
    files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(MmInspect, EverySampleFileIsRecognisedAndValid) {
  const std::vector<std::string> files = SampleFiles();
  ASSERT_GE(files.size(), 5u);
  for (const std::string& file : files) {
    const CommandRun run = RunInspect("'" + file + "'");
    EXPECT_EQ(run.exit_code, 0) << file << ": " << run.err;
    EXPECT_NE(run.out.find("valid"), std::string::npos) << file;
    const CommandRun json = RunInspect("--json '" + file + "'");
    ASSERT_EQ(json.exit_code, 0) << file;
    const nlohmann::json parsed = nlohmann::json::parse(json.out);
    EXPECT_TRUE(parsed.at("valid").get<bool>());
    EXPECT_NE(parsed.at("format").get<std::string>(), "unknown");
    EXPECT_EQ(parsed.at("format").get<std::string>(), DetectFormat(file));
  }
}

TEST(MmInspect, RecognisesFormatsByContentNotByName) {
  const std::string dir = testing::TempDir("inspect-names");
  const std::string model = std::string(MM_SOURCE_ROOT) + "/data-samples/random-momo.h5";
  std::filesystem::copy_file(model, dir + "/model.txt");
  EXPECT_EQ(DetectFormat(dir + "/model.txt"), "model");
  const CommandRun run = RunInspect(dir + "/model.txt");
  EXPECT_EQ(run.exit_code, 0) << run.err;
}

TEST(MmInspect, BadInputGivesOneLineNamingTheFileAndNonZeroExit) {
  const std::string dir = testing::TempDir("inspect-bad");
  std::mt19937 rng(1);
  std::string random_bytes(5000, '\0');
  for (char& c : random_bytes) c = static_cast<char>(rng() & 0xff);
  WriteFileAtomically(dir + "/random.bin", random_bytes);
  WriteFileAtomically(dir + "/empty.h5", "");
  WriteFileAtomically(dir + "/text.txt", "just some words\nand more\n");
  const std::string model = ReadFileBytes(std::string(MM_SOURCE_ROOT) + "/data-samples/random-momo.h5");
  WriteFileAtomically(dir + "/truncated.h5", model.substr(0, model.size() / 2));
  WriteFileAtomically(dir + "/truncated-json.json", "{\"format\": \"mm-landmarks\", \"points\": [");
  std::filesystem::create_directories(dir + "/a-directory");
  for (const std::string name :
       {"random.bin", "empty.h5", "text.txt", "truncated.h5", "truncated-json.json", "a-directory", "missing.h5"}) {
    const std::string path = dir + "/" + name;
    const CommandRun run = RunInspect("'" + path + "'");
    EXPECT_FALSE(run.crashed) << name;
    EXPECT_EQ(run.exit_code, 1) << name;
    EXPECT_EQ(Lines(run.err), 1) << name << ": " << run.err;
    EXPECT_EQ(run.err.rfind("mm-inspect: " + path + ": ", 0), 0u) << run.err;
    EXPECT_TRUE(run.out.empty()) << name;
    // --json reports the same problem as data, and the same exit code.
    const CommandRun json = RunInspect("--json '" + path + "'");
    EXPECT_EQ(json.exit_code, 1);
    const nlohmann::json parsed = nlohmann::json::parse(json.out);
    EXPECT_FALSE(parsed.at("valid").get<bool>());
    EXPECT_NE(parsed.at("error").get<std::string>().find(path), std::string::npos);
  }
  // One bad file among good ones: every file is reported, the exit code says "not all valid".
  const CommandRun mixed =
      RunInspect(std::string(MM_SOURCE_ROOT) + "/data-samples/random-momo.h5 " + dir + "/random.bin");
  EXPECT_EQ(mixed.exit_code, 1);
  EXPECT_NE(mixed.out.find("valid model"), std::string::npos);
  EXPECT_EQ(Lines(mixed.err), 1);
}

TEST(MmInspect, RecognisesATrackFileAndPrintsItsSummary) {
  const std::string dir = testing::TempDir("inspect-track");
  const std::string track = dir + "/clip.track.h5";
  WriteTrackFile(testing::MakeTrack(), track);
  EXPECT_EQ(DetectFormat(track), "track");
  const CommandRun run = RunInspect("'" + track + "'");
  EXPECT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find(track + ": valid track file"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("  frames: 5\n"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("    lost: 1\n"), std::string::npos) << run.out;
  const CommandRun json = RunInspect("--json '" + track + "'");
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const nlohmann::json parsed = nlohmann::json::parse(json.out);
  EXPECT_EQ(parsed.at("format"), "track");
  EXPECT_EQ(parsed.at("summary"), SummarizeTrack(ReadTrackFile(track)));
  EXPECT_EQ(parsed.at("summary").at("status_counts").at("reinitialized"), 2);
  // A damaged track: one line naming the file and the item, exit 1.
  const std::string damaged = dir + "/damaged.h5";
  std::filesystem::copy_file(track, damaged);
  {
    h5::File f = h5::File::OpenReadWrite(damaged);
    f.Delete("/frames/status");
    const std::int32_t codes[5] = {0, 0, 1, 7, 1};
    f.WriteInt32("/frames/status", codes, {5});
    f.Close();
  }
  const CommandRun bad = RunInspect("'" + damaged + "'");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_EQ(Lines(bad.err), 1) << bad.err;
  EXPECT_EQ(bad.err.rfind("mm-inspect: " + damaged + ": /frames/status[3]: ", 0), 0u) << bad.err;
  EXPECT_NE(bad.err.find("found 7"), std::string::npos) << bad.err;
}

TEST(MmInspect, UsageAndHelp) {
  const CommandRun help = RunInspect("--help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("Usage: mm-inspect"), std::string::npos);
  const CommandRun none = RunInspect("");
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_EQ(Lines(none.err), 1);
  const CommandRun unknown = RunInspect("--frobnicate x");
  EXPECT_EQ(unknown.exit_code, 2);
}

}  // namespace
}  // namespace mm
