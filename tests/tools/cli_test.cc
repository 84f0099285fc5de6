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
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "formats/error.h"
#include "formats/version.h"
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
      {"mm-export",
       "mm-export",
       "",
       "mm-export",
       {"-o, --output", "--coefficients", "--expression-components", "--identity-components", "--no-examples",
        "--no-normal-deltas", "-h, --help"},
       "-o",
       "",
       "",
       "--identity-components",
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

// --help reads as a man page does (usage, description, options, exit status, environment, see also), and
// --man prints the page itself: roff that groff formats without a warning, every option in it.
TEST(CliTools, HelpHasManSectionsAndManPagesFormatCleanly) {
  const std::string scratch = std::string(MM_BINARY_DIR) + "/test-scratch/cli-man-" + std::to_string(::getpid());
  std::filesystem::create_directories(scratch);
  const bool have_groff = mm::testing::RunShell("groff --version", scratch).exit_code == 0;
  for (const Command& c : Commands()) {
    const ToolRun help = RunTool(c.command + " --help");
    for (const char* section : {"Environment:\n  NO_COLOR", "See also: "}) {
      EXPECT_NE(help.out.find(section), std::string::npos) << c.command << " --help lacks " << section;
    }
    const ToolRun man = RunTool(c.command + " --man");
    ASSERT_EQ(man.exit_code, 0) << c.command << " --man: " << man.err;
    EXPECT_EQ(man.err, "") << c.command;
    std::string page = c.command;
    std::replace(page.begin(), page.end(), ' ', '-');
    if (c.command == "mm-build build") page = "mm-build-build";
    std::string upper = page;
    for (char& ch : upper) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    EXPECT_NE(man.out.find(".TH " + upper + " 1 "), std::string::npos) << c.command;
    for (const char* section : {".SH NAME\n", ".SH SYNOPSIS\n", ".SH DESCRIPTION\n", ".SH OPTIONS\n",
                                ".SH EXIT STATUS\n", ".SH ENVIRONMENT\n", ".SH SEE ALSO\n"}) {
      EXPECT_NE(man.out.find(section), std::string::npos) << c.command << " --man lacks " << section;
    }
    for (const std::string& option : c.options) {
      const std::string name = option.substr(option.rfind(' ') == std::string::npos ? 0 : option.rfind(' ') + 1);
      std::string roff = "\\fB";
      for (char ch : name) roff += ch == '-' ? std::string("\\-") : std::string(1, ch);
      EXPECT_NE(man.out.find(roff + "\\fR"), std::string::npos) << c.command << " --man lacks " << name;
    }
    if (!have_groff) continue;
    const std::string file = scratch + "/" + page + ".1";
    std::ofstream(file) << man.out;
    const ToolRun lint = mm::testing::RunShell("groff -man -Tutf8 -ww -z " + file, scratch);
    EXPECT_EQ(lint.exit_code, 0) << page;
    EXPECT_EQ(lint.err, "") << page << ": groff warns";
    const ToolRun shown = mm::testing::RunShell("groff -man -Tutf8 -P-cbou " + file, scratch);  // plain text
    EXPECT_NE(shown.out.find("NAME\n       " + page + " - "), std::string::npos)
        << page << ": " << shown.out.substr(0, 300);
  }
  std::filesystem::remove_all(scratch);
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

// ------------------------------------------------------------------------------------------------ conventions

// What `git rev-parse HEAD` says of the source tree now ("" when it is not a git checkout or git is absent).
std::string SourceCommit() {
  const ToolRun r =
      mm::testing::RunShell("git -C " + std::string(MM_SOURCE_ROOT) + " rev-parse --verify HEAD",
                            std::string(MM_BINARY_DIR) + "/test-scratch/cli-test-" + std::to_string(::getpid()));
  std::string out = r.exit_code == 0 ? r.out : "";
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

TEST(CliTools, VersionNamesToolVersionAndCommit) {
  const std::regex line(R"(([a-z-]+) ([0-9]+\.[0-9]+\.[0-9]+) \(git (([0-9a-f]{40})(-dirty)?|unknown)\)\n)");
  const std::string head = SourceCommit();
  std::set<std::string> tools;
  for (const Command& c : Commands()) {
    tools.insert(c.tool);
    // Alone (RunMain) for the tool; among other options (the Parser) for each command.
    for (const std::string& run : {c.tool + " --version", c.command + " --version", c.command + " --help --version"}) {
      const ToolRun r = RunTool(run);
      std::smatch m;
      ASSERT_EQ(r.exit_code, 0) << run << ": " << r.err;
      EXPECT_EQ(r.err, "") << run;
      if (run.find("--help") != std::string::npos) continue;  // help first, then done
      ASSERT_TRUE(std::regex_match(r.out, m, line)) << run << ": \"" << r.out << "\"";
      EXPECT_EQ(m[1], c.tool) << run;
      EXPECT_EQ(m[2], MM_TOOLKIT_VERSION) << run;
      EXPECT_EQ(m[3], GitCommit()) << run << ": not the commit this build embeds";
      // Built from this checkout: the commit is its HEAD (run the tests after building, as ctest does).
      if (!head.empty()) {
        EXPECT_EQ(m[4], head) << run;
      }
    }
  }
  EXPECT_EQ(tools.size(), 10u);
}

// The bash completion of a command line, as bash computes it with the tool's own --completion script:
// the words offered for the last word of `words`.
std::vector<std::string> Complete(const std::string& tool, const std::vector<std::string>& words) {
  const std::string dir = std::string(MM_BINARY_DIR) + "/test-scratch/cli-test-" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  std::ofstream script(dir + "/complete.sh");
  script << "source <('" << MM_BINARY_DIR << "/bin/" << tool << "' --completion bash)\nCOMP_WORDS=(";
  for (const std::string& w : words) script << "'" << w << "' ";
  script << ")\nCOMP_CWORD=" << words.size() - 1 << "\n"
         << "complete -p " << tool << " >/dev/null || exit 3\n"
         << "_" << std::regex_replace(tool, std::regex("-"), "_") << "\nprintf '%s\\n' \"${COMPREPLY[@]}\"\n";
  script.close();
  const ToolRun r = mm::testing::RunShell("bash " + dir + "/complete.sh", dir);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::string> offered;
  std::stringstream lines(r.out);
  for (std::string w; std::getline(lines, w);) offered.push_back(w);
  return offered;
}

TEST(CliTools, BashCompletionOffersTheOptionTable) {
  for (const Command& c : Commands()) {
    std::vector<std::string> words;
    std::stringstream command(c.command);
    for (std::string w; command >> w;) words.push_back(w);
    words.push_back("-");
    const std::vector<std::string> offered = Complete(c.tool, words);
    const std::set<std::string> offered_set(offered.begin(), offered.end());
    // Every option of the table, and nothing else: each offered name is one --help lists.
    for (const std::string& option : c.options) {
      std::stringstream names(option);
      for (std::string name; std::getline(names, name, ',');) {
        name.erase(0, name.find_first_not_of(' '));
        EXPECT_TRUE(offered_set.count(name)) << c.command << ": completion lacks " << name;
      }
    }
    EXPECT_TRUE(offered_set.count("--version")) << c.command;
    const std::string help = RunTool(c.command + " --help").out;
    for (const std::string& name : offered) {
      const bool listed =
          help.find("  " + name + " ") != std::string::npos || help.find("  " + name + "\n") != std::string::npos ||
          help.find(", " + name + " ") != std::string::npos || help.find(", " + name + "\n") != std::string::npos ||
          help.find("  " + name + ", ") != std::string::npos;
      EXPECT_TRUE(listed) << c.command << ": completion offers " << name << ", --help does not list it";
    }
  }
  // A prefix completes to the one option; the value of an option taking one completes as a file name.
  EXPECT_EQ(Complete("mm-render", {"mm-render", "--wid"}), std::vector<std::string>{"--width"});
  const std::string dir = std::string(MM_BINARY_DIR) + "/test-scratch/cli-test-" + std::to_string(::getpid());
  std::ofstream(dir + "/model-for-completion.h5").put('x');
  EXPECT_EQ(Complete("mm-render", {"mm-render", "--fit", dir + "/model-for-compl"}),
            std::vector<std::string>{dir + "/model-for-completion.h5"});
  // mm-build: its commands in the first place, then each command's own options.
  const std::vector<std::string> first = Complete("mm-build", {"mm-build", "in"});
  EXPECT_EQ(first, std::vector<std::string>{"ingest"});
  const std::vector<std::string> ingest = Complete("mm-build", {"mm-build", "ingest", "--ax"});
  EXPECT_EQ(std::set<std::string>(ingest.begin(), ingest.end()), (std::set<std::string>{"--axis-x", "--axis-z"}));
}

TEST(CliTools, CompletionOfAnotherShellIsBadUsage) {
  const ToolRun r = RunTool("mm-render --completion zsh");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "mm-render: --completion: expected \"bash\", found \"zsh\" (see mm-render --help)\n");
}

// Progress lines: on a terminal rewritten in place; elsewhere (here: stderr is a file) whole lines at a
// modest rate, the last one always.
TEST(CliProgress, PlainLinesAtAModestRateWhenNotATerminal) {
  const std::string dir = std::string(MM_BINARY_DIR) + "/test-scratch/cli-test-" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/progress.txt";
  std::fflush(stderr);
  const int saved = ::dup(2);
  FILE* file = std::fopen(path.c_str(), "w");
  ASSERT_NE(file, nullptr);
  ::dup2(::fileno(file), 2);
  {
    Progress progress(3600.0);  // one plain line an hour at most: the first update and the last
    EXPECT_FALSE(progress.terminal());
    for (int i = 1; i <= 1000; ++i) progress.Update("step " + std::to_string(i) + "/1000");
    progress.Done();
    progress.Done();  // idempotent
    Progress every(0.0);
    every.Update("a");
    every.Update("b");
    every.Done();
  }
  std::cerr.flush();
  ::dup2(saved, 2);
  ::close(saved);
  std::fclose(file);
  EXPECT_EQ(mm::testing::Slurp(path), "step 1/1000\nstep 1000/1000\na\nb\n");
}

}  // namespace
}  // namespace mm::cli
