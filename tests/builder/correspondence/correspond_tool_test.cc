// `mm-build correspond` as a user runs it, on a few scans of the synthetic scanner: one valid
// correspondence file per scan, a report against the ground truth, clear errors for bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "builder/correspondence/correspond_stage.h"
#include "formats/correspondence_file.h"
#include "formats/error.h"

namespace mm {
namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string err;
};

Result RunCommand(const std::string& command) {
  const std::string err_file = fs::temp_directory_path() / ("mm-corr-tool-" + std::to_string(::getpid()) + ".err");
  const int status = std::system((command + " >/dev/null 2>" + err_file).c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(err_file);
  std::stringstream ss;
  ss << in.rdbuf();
  r.err = ss.str();
  return r;
}

const std::string kBin = std::string(MM_BINARY_DIR) + "/bin/";

std::string Dataset() {
  static const std::string dir = [] {
    // Per process: ctest runs the tests of this file in parallel processes.
    const std::string d = std::string(MM_BINARY_DIR) + "/test-scratch/corr-tool-data-" + std::to_string(::getpid());
    fs::remove_all(d);
    const Result r = RunCommand(kBin + "mm-synth --out " + d +
                                " --identities 0 --no-previews --quiet --only expressions/open-2,expressions/sil,"
                                "expressions/open-1,expressions/open-7");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return d;
  }();
  return dir;
}

TEST(CorrespondTool, WritesOneValidFilePerScanAndAReport) {
  const std::string data = Dataset();
  const std::string out = std::string(MM_BINARY_DIR) + "/test-scratch/corr-tool-out-" + std::to_string(::getpid());
  fs::remove_all(out);
  const Result r = RunCommand(kBin + "mm-build correspond --reference " + data + "/expressions/open-2.exr " + data +
                              "/expressions/sil.exr " + data + "/expressions/open-1.exr " + data +
                              "/expressions/open-7.exr -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"expressions-sil", "expressions-open-1", "expressions-open-7"}) {
    const CorrespondenceFile file = ReadCorrespondenceFile(out + "/" + name + ".corr.h5");
    EXPECT_GT(file.num_vertices(), 10000);
    ASSERT_TRUE(file.evaluation.has_value()) << name;
  }
  const nlohmann::json report = nlohmann::json::parse(std::ifstream(out + "/report.json"));
  ASSERT_EQ(report.at("scans").size(), 3u);
  for (const auto& s : report["scans"]) {
    // Batches come from the dataset manifest; batch 1 scans meet the 0.5 mm / 1.5 mm bar.
    if (s.at("batch").get<int>() == 1) {
      EXPECT_LT(s.at("mean_mm").get<double>(), 0.5) << s.dump();
      EXPECT_LT(s.at("p95_mm").get<double>(), 1.5) << s.dump();
    } else {
      // Later batches are bootstrapped; the report measures both matches and keeps the bootstrapped one
      // unless its colour residual is clearly higher (without looking at the ground truth).
      EXPECT_TRUE(s.contains("bootstrap_mean_mm") && s.contains("direct_mean_mm")) << s.dump();
      const bool boot = s.at("method").get<std::string>() == "bootstrap";
      const double acceptance = CorrespondStageOptions().bootstrap_acceptance;
      EXPECT_EQ(boot, s.at("bootstrap_color_residual").get<double>() <
                          acceptance * s.at("direct_color_residual").get<double>());
      EXPECT_LT(s.at("mean_mm").get<double>(), 2.5) << s.dump();
    }
  }
}

TEST(CorrespondTool, BadInputGivesOneLineAndNonZeroExit) {
  const std::string data = Dataset();
  const std::string out = std::string(MM_BINARY_DIR) + "/test-scratch/corr-tool-bad";
  const Result missing = RunCommand(kBin + "mm-build correspond --reference " + data + "/nope.exr " + data +
                                    "/expressions/sil.exr -o " + out);
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(std::count(missing.err.begin(), missing.err.end(), '\n'), 2) << missing.err;  // progress + error
  EXPECT_NE(missing.err.find("nope.exr"), std::string::npos);
  const Result no_scans =
      RunCommand(kBin + "mm-build correspond --reference " + data + "/expressions/sil.exr -o " + out);
  EXPECT_EQ(no_scans.exit_code, 2);
  const Result no_reference = RunCommand(kBin + "mm-build correspond " + data + "/expressions/sil.exr -o " + out);
  EXPECT_EQ(no_reference.exit_code, 2);
  const Result help = RunCommand(kBin + "mm-build correspond --help");
  EXPECT_EQ(help.exit_code, 0);
}

}  // namespace
}  // namespace mm
