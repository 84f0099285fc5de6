// The tools' one option layer (tools/cli.h): its value rules and parser, and every executable run as a user
// runs it: --help lists each option; an unknown option, a missing value, a bad or out-of-range number give
// exit 2 and exactly one stderr line, worded the same in every tool.
#include "tools/cli.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "formats/error.h"
#include "tests/tools/tool_run.h"

namespace mm::cli {
namespace {

// ------------------------------------------------------------------------------------------------ values

TEST(CliValues, FiniteNumbersIntegersAndLists) {
  EXPECT_EQ(ToFiniteNumber("-.5"), -0.5);
  EXPECT_EQ(ToFiniteNumber("1e3"), 1000.0);
  for (const char* bad : {"", "x", "1x", "1 ", "1e400", "nan", "inf"}) EXPECT_FALSE(ToFiniteNumber(bad)) << bad;
  EXPECT_EQ(ToInteger("3.0", Integers()), 3.0);
  EXPECT_FALSE(ToInteger("2.5", Integers()));
  EXPECT_FALSE(ToInteger("-1", IntegersFrom(0)));
  EXPECT_FALSE(ToInteger("8", IntegersFrom(1, 7)));
  EXPECT_EQ(Integers().Phrase(), "an integer");
  EXPECT_EQ(IntegersFrom(0).Phrase(), "an integer >= 0");
  EXPECT_EQ(IntegersFrom(0, 1e9).Phrase(), "an integer >= 0");
  EXPECT_EQ(IntegersFrom(1, 7).Phrase(), "an integer in [1, 7]");
  EXPECT_EQ(ToNumbers("1,-2,3.5", 3), (std::vector<double>{1, -2, 3.5}));
  for (const char* bad : {"1,2", "1,2,3,4", "1,a,3", "1,2,", ",1,2", "1,,2"}) EXPECT_FALSE(ToNumbers(bad, 3)) << bad;
}

std::string UsageMessage(Parser& parser, const std::vector<std::string>& args) {
  try {
    parser.Parse(args);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

TEST(CliParser, ValuesAsTheToolsAlwaysTookThem) {
  double pitch = 0;
  int width = 0;
  std::string name;
  std::vector<std::string> only, positionals;
  bool flag = false;
  Parser parser("tool", "Usage: tool", "");
  parser.Number("--pitch", &pitch, "DEG", "");
  parser.Int("--width", &width, Integers(), "N", "");
  parser.Text("-n,--name", &name, "NAME", "");
  parser.List("--only", &only, "A[,B]", "");
  parser.Flag("--flag", &flag, "");
  parser.Positionals("FILE", &positionals);
  // The next argument is the value whatever it looks like; the last of a repeated option counts; a list adds up.
  ASSERT_TRUE(parser.Parse({"a", "--pitch", "-.5", "-n", "-x", "--width", "2", "--width=3.0", "--only", "p,,q",
                            "--only", "r", "--flag", "-", "b"}));
  EXPECT_EQ(pitch, -0.5);
  EXPECT_EQ(width, 3);
  EXPECT_EQ(name, "-x");
  EXPECT_EQ(only, (std::vector<std::string>{"p", "q", "r"}));
  EXPECT_TRUE(flag);
  EXPECT_EQ(positionals, (std::vector<std::string>{"a", "-", "b"}));
}

TEST(CliParser, ParseErrorsAreOneUsageLine) {
  double pitch = 0;
  Parser parser("mm-x sub", "Usage: mm-x sub", "", "", "sub: ");
  parser.Number("--pitch", &pitch, "DEG", "");
  EXPECT_EQ(UsageMessage(parser, {"--bogus"}), "sub: unknown option --bogus");
  EXPECT_EQ(UsageMessage(parser, {"--pitch"}), "sub: --pitch: missing value");
  EXPECT_EQ(UsageMessage(parser, {"--pitch", "x"}), "sub: --pitch: expected a finite number, found \"x\"");
  EXPECT_EQ(UsageMessage(parser, {"stray"}), "sub: unexpected argument \"stray\"");
  try {
    CheckUsage([] { throw OptionsError("Options.threads = 0: must be >= 1"); }, "sub: ", "mm-x sub");
    ADD_FAILURE() << "no UsageError";
  } catch (const UsageError& e) {
    EXPECT_EQ(std::string(e.what()), "sub: Options.threads = 0: must be >= 1");
    EXPECT_EQ(e.help_command(), "mm-x sub");
  }
}

// ------------------------------------------------------------------------------------------------ the tools

using mm::testing::Lines;
using mm::testing::ToolRun;

ToolRun RunTool(const std::string& command_line) {
  return mm::testing::RunTool(command_line,
                              std::string(MM_BINARY_DIR) + "/test-scratch/cli-test-" + std::to_string(::getpid()));
}

// One command of a tool and what its option table holds.
struct Command {
  std::string tool;     // "mm-build"
  std::string command;  // what is run: "mm-build ingest"
  std::string prefix;   // before each message: "ingest: "
  std::string help;     // whose --help the message points to
  std::vector<std::string> options;
  std::string value_option;                           // takes a value: given last, it misses it
  std::string number_option, number_rule;             // a number and the rule a non-number breaks
  std::string range_option, range_value, range_rule;  // an integer out of its range (or empty)
};

std::vector<Command> Commands() {
  return {
      {"mm-inspect", "mm-inspect", "", "mm-inspect", {"--json", "--brief", "-h, --help"}, "", "", "", "", "", ""},
      {"mm-render",
       "mm-render",
       "",
       "mm-render",
       {"--coefficients", "--random-seed", "--random-scale",    "--fit",
        "--neutral",      "--model-color", "--expression",      "--save-coefficients",
        "--width",        "--height",      "--pitch",           "--yaw",
        "--roll",         "--translation", "--focal",           "--principal-point",
        "--ambient",      "--directional", "--light-direction", "--specular",
        "--shininess",    "--contrast",    "--gains",           "--offsets",
        "--background",   "--antialias",   "-o, --output",      "--mesh",
        "-h, --help"},
       "--width",
       "--yaw",
       "a finite number",
       "--random-seed",
       "-1",
       "an integer >= 0"},
      {"mm-synth",
       "mm-synth",
       "",
       "mm-synth",
       {"--out", "--seed", "--identities", "--noise", "--head-motion", "--only", "--no-ground-truth", "--no-previews",
        "--quiet", "-h, --help"},
       "--out",
       "--noise",
       "a finite number",
       "--seed",
       "-1",
       "an integer >= 0"},
      {"mm-build",
       "mm-build ingest",
       "ingest: ",
       "mm-build ingest",
       {"-o, --output", "--units", "--up", "--axis-x", "--axis-z", "--origin-y", "--min-incidence", "--subject",
        "--label", "--preview", "-h, --help"},
       "-o",
       "--axis-x",
       "a finite number",
       "",
       "",
       ""},
      {"mm-build",
       "mm-build correspond",
       "correspond: ",
       "mm-build correspond",
       {"--reference", "-o, --output", "--batches", "--no-bootstrap", "--write-flow", "--no-previews", "--threads",
        "--mesh-step", "-h, --help"},
       "--reference",
       "--threads",
       "an integer",
       "",
       "",
       ""},
      {"mm-build",
       "mm-build build",
       "build: ",
       "mm-build",
       {"-o, --output", "--work", "--expression-reference", "--identity-reference", "--reference-landmarks",
        "--skip-bad-scans", "--threads", "--max-identities", "--max-identity-components", "--max-expression-components",
        "--report", "--list-jobs", "--job", "--no-previews", "--quiet", "-h, --help"},
       "-o",
       "--max-identities",
       "an integer",
       "",
       "",
       ""},
      {"mm-fit",
       "mm-fit",
       "",
       "mm-fit",
       {"--model", "--landmarks", "--face", "--upsample", "--predictor", "--save-landmarks", "--method", "--seed",
        "--sigma-image", "--sigma-feature", "--effective-pixels", "--prior-scale", "--no-texture", "-o, --output",
        "--pictures", "--mesh", "--report", "-q, --quiet", "-h, --help"},
       "--model",
       "--sigma-image",
       "a finite number",
       "--upsample",
       "7",
       "an integer in [0, 3]"},
      {"mm-analyze",
       "mm-analyze",
       "",
       "mm-analyze",
       {"--subspace-angle", "--quality", "--json", "--control-size", "-o, --output", "--max-held-out", "--curve-points",
        "-h, --help"},
       "--json",
       "--curve-points",
       "an integer >= 0",
       "--control-size",
       "-1",
       "an integer >= 0"},
      {"mm-reanimate",
       "mm-reanimate",
       "",
       "mm-reanimate",
       {"--fit",          "--track",        "--keep-audio",  "--model",      "--expression",      "--amount",
        "--viseme",       "--coefficients", "--neutral",     "--text",       "--audio",           "--transcript",
        "--phonemes",     "--voice",        "--rate",        "--fps",        "--supersampling",   "--interpolation",
        "--rest-neutral", "--strip",        "--visemes-out", "-o, --output", "--no-continuation", "--no-image-detail",
        "-q, --quiet",    "-h, --help"},
       "--fit",
       "--amount",
       "a finite number",
       "--supersampling",
       "20",
       "an integer in [1, 16]"},
      {"mm-track",
       "mm-track",
       "",
       "mm-track",
       {"--model", "-o, --output", "--frames", "--landmarks", "--key-frames", "--upsample", "--predictor",
        "--components", "--lost-cost-factor", "--no-reinit", "--overlay-video", "--strip-frames", "-q, --quiet",
        "-h, --help"},
       "--model",
       "--lost-cost-factor",
       "a finite number",
       "--key-frames",
       "4",
       "an integer in [1, 3]"},
      {"mm-speech",
       "mm-speech",
       "",
       "mm-speech",
       {"--text", "-o, --output", "--voice", "--rate", "--pitch", "--audio", "--transcript", "--model-dir",
        "--dictionary", "--min-confidence", "--no-guess", "--words-out", "--phonemes", "--phonemes-out",
        "--visemes-out", "--phoneme-set", "--stop-lead-ms", "-h, --help"},
       "--text",
       "--min-confidence",
       "a finite number",
       "--rate",
       "10",
       "an integer in [80, 450]"},
  };
}

// Exit 2 and exactly the one line "TOOL: PREFIX MESSAGE (see HELP --help)".
void ExpectUsageLine(const Command& c, const std::string& args, const std::string& message) {
  const ToolRun r = RunTool(c.command + " " + args);
  EXPECT_EQ(r.exit_code, 2) << c.command << " " << args << ": " << r.err;
  EXPECT_EQ(Lines(r.err), 1) << c.command << " " << args << ": " << r.err;
  EXPECT_EQ(r.err, c.tool + ": " + c.prefix + message + " (see " + c.help + " --help)\n") << c.command << " " << args;
  EXPECT_EQ(r.out, "") << c.command << " " << args;
}

TEST(CliTools, HelpListsEveryOption) {
  for (const Command& c : Commands()) {
    for (const char* help : {"--help", "-h"}) {
      const ToolRun r = RunTool(c.command + " " + help);
      EXPECT_EQ(r.exit_code, 0) << c.command;
      EXPECT_EQ(r.err, "") << c.command;
      EXPECT_EQ(r.out.rfind("Usage: ", 0), 0u) << c.command << ": " << r.out;
      for (const std::string& option : c.options) {
        EXPECT_NE(r.out.find("  " + option + " "), std::string::npos) << c.command << " --help lacks " << option;
      }
    }
  }
  const ToolRun top = RunTool("mm-build --help");
  EXPECT_EQ(top.exit_code, 0);
  for (const char* command : {"ingest MESH", "correspond --reference", "help [COMMAND]"}) {
    EXPECT_NE(top.out.find(command), std::string::npos) << command;
  }
}

TEST(CliTools, UnknownOptionMissingValueBadNumberInOneWording) {
  for (const Command& c : Commands()) {
    ExpectUsageLine(c, "--bogus", "unknown option --bogus");
    if (!c.value_option.empty()) ExpectUsageLine(c, c.value_option, c.value_option + ": missing value");
    if (!c.number_option.empty()) {
      ExpectUsageLine(c, c.number_option + " x", c.number_option + ": expected " + c.number_rule + ", found \"x\"");
    }
    if (!c.range_option.empty()) {
      ExpectUsageLine(c, c.range_option + " " + c.range_value,
                      c.range_option + ": expected " + c.range_rule + ", found \"" + c.range_value + "\"");
    }
  }
}

}  // namespace
}  // namespace mm::cli
