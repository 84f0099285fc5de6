// Shared by the thin executables: one option table per tool (or sub-command) on CLI11, its --help generated
// from that table, every parse error one line in the same wording, and every exception one line
// "TOOL: message" with an exit code.
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <exception>
#include <functional>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "formats/error.h"

namespace mm::cli {

// Exit codes: 0 success, 1 bad input or failed job, 2 bad usage.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

// Bad usage: RunMain prints "TOOL: message (see HELP --help)" and exits with kExitUsage. `help_command` is
// the command whose --help explains (e.g. "mm-build ingest"); empty: the tool itself.
class UsageError : public std::runtime_error {
 public:
  explicit UsageError(const std::string& message, std::string help_command = "")
      : std::runtime_error(message), help_command_(std::move(help_command)) {}
  const std::string& help_command() const { return help_command_; }

 private:
  std::string help_command_;
};

// Runs `body` on the arguments after the program name; maps what it throws to one line on stderr and an
// exit code: UsageError and OptionsError (a value out of its range, wherever it is checked) 2, anything
// else 1.
int RunMain(const char* tool, int argc, char** argv, const std::function<int(const std::vector<std::string>&)>& body);

// Runs a tool's own checks of its options (the options structs' Check) and returns what `checks` returns:
// an OptionsError they throw is bad usage (exit 2), "PREFIX message (see HELP_COMMAND --help)".
template <typename Checks>
auto CheckUsage(const Checks& checks, const std::string& prefix = "", const std::string& help_command = "")
    -> decltype(checks()) {
  try {
    return checks();
  } catch (const OptionsError& e) {
    throw UsageError(prefix + e.what(), help_command);
  }
}

inline bool IsHelp(const std::string& arg) { return arg == "--help" || arg == "-h"; }

// ---- conventions every tool keeps ----

// "TOOL 0.1.0 (git COMMIT)": the toolkit version and the commit the binary was built from (formats/version.h;
// "COMMIT-dirty" when built from changed files, "unknown" outside a git checkout). `command` may be a
// sub-command ("mm-build ingest"): its tool is the first word. RunMain prints it for `TOOL --version`, and
// every Parser for --version anywhere among its options.
std::string VersionLine(const std::string& command);

// The installed tools, for "See also" (help and man pages) and the install step.
const std::vector<std::string>& ToolNames();

// The bash completion of a tool with sub-commands (mm-build): `tool` completes `commands` (and files) in
// the first place, then hands over to each command's function, printed before by that command's Parser
// (Parser::Completion: "_mm_build_ingest"); any other first word is `default_command`.
std::string DispatchCompletion(const std::string& tool, const std::vector<std::string>& commands,
                               const std::string& default_command);

// One progress line on stderr. On a terminal it is rewritten in place ("\r"; the rest of the old line is
// cleared with "\033[K", or overwritten with spaces when NO_COLOR is set: no escape codes then). Anywhere
// else (a log, a pipe, TERM=dumb) whole lines, at most one per `plain_interval_s` and the last one at
// Done(), so that a log does not fill with thousands of updates.
class Progress {
 public:
  explicit Progress(double plain_interval_s = 5.0);
  // True when stderr is a terminal (and TERM is not "dumb").
  bool terminal() const { return terminal_; }
  void Update(const std::string& line);
  // Ends the progress: a newline on a terminal, the last update if not printed yet elsewhere. Idempotent.
  void Done();

 private:
  bool terminal_ = false, no_color_ = false, pending_ = false, open_ = false;
  double plain_interval_s_ = 5.0;
  std::size_t last_width_ = 0;
  std::string last_line_;
  std::chrono::steady_clock::time_point last_print_{};
};

// ---- values: the whole text or nothing ----

// The whole of `text` as a finite number (std::stod syntax), or nothing.
std::optional<double> ToFiniteNumber(const std::string& text);

// `text` as exactly `n` comma-separated finite numbers ("x,y,z"), or nothing.
std::optional<std::vector<double>> ToNumbers(const std::string& text, int n);

// The whole of `text` as a finite number; a UsageError naming `option` otherwise.
double ParseNumber(const std::string& option, const std::string& text);

// The integers an option accepts (as doubles: every bound is exactly representable). Phrase() words the rule
// for messages: "an integer", "an integer >= 0", "an integer in [1, 7]" (bounds beyond a billion unsaid).
struct IntegerRange {
  double min = std::numeric_limits<int>::min();
  double max = std::numeric_limits<int>::max();
  std::string Phrase() const;
};
inline IntegerRange Integers() { return {}; }
inline IntegerRange IntegersFrom(double min, double max = std::numeric_limits<int>::max()) { return {min, max}; }

// `text` as an integer within `range` (written as any number: "3", "3.0", "3e0"), or nothing.
std::optional<double> ToInteger(const std::string& text, const IntegerRange& range);

// ---- validators for CLI11 options: each explains a rejected value as "expected ..., found \"TEXT\"" ----

CLI::Validator FiniteNumber();
CLI::Validator Integer(const IntegerRange& range);
CLI::Validator NumberList(int n);  // "x,y,z" for n = 3

// ---- one option table ----

// A tool's (or sub-command's) options on a CLI::App. --help prints, from the same table:
//   USAGE, a blank line, DESCRIPTION, each group of options ("Options:" unless Group() names another) with
//   its value names and help texts (a "\n" in a help text continues it on the next line), then FOOTER.
// Every option that takes a value takes the next argument whatever it looks like ("--pitch -.5"), repeated
// options keep the last value (except List), and no option is required by CLI11: the tool checks what it
// needs and says so in its own words.
class Parser {
 public:
  // `command` names the command in messages and in "(see COMMAND --help)": "mm-render", "mm-build ingest".
  // `prefix` goes before every usage message ("ingest: " for a sub-command, "" for a tool).
  Parser(std::string command, std::string usage, std::string description, std::string footer = "",
         std::string prefix = "");

  CLI::App& app() { return *app_; }
  // The options added after this are listed under `heading` in --help.
  void Group(const std::string& heading) { group_ = heading; }

  CLI::Option* Flag(const std::string& names, bool* target, const std::string& help);  // sets *target = true
  CLI::Option* Flag(const std::string& names, std::function<void()> on, const std::string& help);
  CLI::Option* Text(const std::string& names, std::string* target, const std::string& value, const std::string& help);
  // Positional arguments, all of them in order (the tool checks their number).
  CLI::Option* Positionals(const std::string& name, std::vector<std::string>* target);

  // A finite number into *target (double, float or std::optional of them).
  template <typename T>
  CLI::Option* Number(const std::string& names, T* target, const std::string& value, const std::string& help) {
    return Add(names, value, help,
               [target](const std::string& text) { *target = static_cast<T>(*ToFiniteNumber(text)); })
        ->check(FiniteNumber());
  }
  // An integer in `range` into *target (any integer type).
  template <typename T>
  CLI::Option* Int(const std::string& names, T* target, const IntegerRange& range, const std::string& value,
                   const std::string& help) {
    return Add(names, value, help,
               [target, range](const std::string& text) { *target = static_cast<T>(*ToInteger(text, range)); })
        ->check(Integer(range));
  }
  // `n` comma-separated finite numbers, handed to `set`.
  CLI::Option* Numbers(const std::string& names, int n, std::function<void(const std::vector<double>&)> set,
                       const std::string& value, const std::string& help);
  // A comma-separated list; every occurrence adds its non-empty items, in order.
  CLI::Option* List(const std::string& names, std::vector<std::string>* target, const std::string& value,
                    const std::string& help);

  // Parses `args` (without the program name). False when help, the version (--version), the completion
  // script ("--completion bash" as the only arguments) or the man page ("--man" alone) was asked for: it
  // has been printed and the tool returns kExitOk. Every CLI11 parse error becomes one UsageError: "PREFIX unknown
  // option --x", "PREFIX--x: missing value", "PREFIX--x: expected ..., found \"TEXT\"".
  bool Parse(const std::vector<std::string>& args);

  // The help text (the table as it is now, with -h, --help at the end of its last group), laid out as a
  // man page is: usage, description, the option groups, the footer (exit status), the environment and
  // the related commands.
  std::string Help();

  // The same table as a man(7) page in roff (what Parse prints for "--man" as the only argument; the
  // install step writes it to share/man/man1): NAME, SYNOPSIS, DESCRIPTION, OPTIONS (one subsection per
  // group), EXIT STATUS (the footer's "Exit status:" sentence), NOTES (the rest of the footer),
  // ENVIRONMENT, SEE ALSO. A sub-command's page is named with a dash: mm-build-ingest(1).
  std::string ManPage();

  // The bash completion script of this table (what Parse prints for "--completion bash"): a function
  // "_TOOL" registered with `complete` for a tool; for a sub-command (a prefix is given) the function
  // "_TOOL_SUB" alone, which DispatchCompletion calls. Options complete from the table; the value of an
  // option that takes one, and positional arguments, complete as file names.
  std::string Completion();

  // A usage error of this command, worded as the parse errors are ("PREFIX message").
  UsageError Error(const std::string& message) const { return UsageError(prefix_ + message, command_); }

 private:
  CLI::Option* Add(const std::string& names, const std::string& value, const std::string& help,
                   std::function<void(const std::string&)> set);
  void AddHelpFlag();
  std::string FunctionName() const;
  std::vector<std::string> JoinValues(const std::vector<std::string>& args) const;
  [[noreturn]] void Fail(const std::string& message) const { throw Error(message); }

  std::string command_, prefix_, group_ = "Options";
  std::unique_ptr<CLI::App> app_;
};

}  // namespace mm::cli
