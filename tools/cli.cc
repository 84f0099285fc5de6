#include "tools/cli.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <set>
#include <sstream>

#include "formats/version.h"

namespace mm::cli {

int RunMain(const char* tool, int argc, char** argv, const std::function<int(const std::vector<std::string>&)>& body) {
  try {
    const std::vector<std::string> args(argv + 1, argv + argc);
    if (args.size() == 1 && args[0] == "--version") {
      std::cout << VersionLine(tool) << "\n";
      return kExitOk;
    }
    return body(args);
  } catch (const UsageError& e) {
    const std::string help = e.help_command().empty() ? tool : e.help_command();
    std::cerr << tool << ": " << e.what() << " (see " << help << " --help)\n";
    return kExitUsage;
  } catch (const OptionsError& e) {
    // An option out of its range is bad usage wherever it is checked (every tool exits 2 for it).
    std::cerr << tool << ": " << e.what() << " (see " << tool << " --help)\n";
    return kExitUsage;
  } catch (const std::bad_alloc&) {
    std::cerr << tool << ": out of memory\n";
    return kExitFailure;
  } catch (const std::exception& e) {
    std::cerr << tool << ": " << e.what() << "\n";
    return kExitFailure;
  } catch (...) {
    std::cerr << tool << ": unknown error\n";
    return kExitFailure;
  }
}

// ------------------------------------------------------------------------------------------------ conventions

std::string VersionLine(const std::string& command) {
  return command.substr(0, command.find(' ')) + " " + ToolkitVersion() + " (git " + GitCommit() + ")";
}

const std::vector<std::string>& ToolNames() {
  static const std::vector<std::string> names = {"mm-inspect", "mm-synth", "mm-build",  "mm-analyze",   "mm-render",
                                                 "mm-export",  "mm-fit",   "mm-speech", "mm-reanimate", "mm-track"};
  return names;
}

namespace {

// The ENVIRONMENT of every tool (Progress, the atomic writes, the model file's provenance).
constexpr const char* kEnvironment[][2] = {
    {"NO_COLOR", "when set and not empty, progress lines carry no escape codes (https://no-color.org)"},
    {"TERM", "dumb, or standard error not a terminal: progress as whole lines, at most one per 5 s"},
    {"TMPDIR", "where temporary files go when they need not sit beside their output"},
    {"SOURCE_DATE_EPOCH", "the creation time recorded in model files (reproducible builds)"},
};

// "mm-build ingest" -> "mm-build-ingest" (a sub-command's man page).
std::string PageName(const std::string& command) {
  std::string name = command;
  std::replace(name.begin(), name.end(), ' ', '-');
  return name;
}

// The related commands of `command`: every tool but its own, as man page references.
std::string SeeAlso(const std::string& command, const char* separator) {
  const std::string tool = command.substr(0, command.find(' '));
  std::string text;
  for (const std::string& t : ToolNames()) {
    if (t == tool && command == tool) continue;
    if (!text.empty()) text += separator;
    text += t;
    text += "(1)";
  }
  return text;
}

// Text for roff: backslashes escaped, a line that starts with a dot or a quote protected.
std::string Roff(const std::string& text) {
  std::string out;
  bool line_start = true;
  for (char c : text) {
    if (line_start && (c == '.' || c == '\'')) out += "\\&";
    if (c == '\\') {
      out += "\\e";
    } else if (c == '-') {
      out += "\\-";
    } else {
      out += c;
    }
    line_start = c == '\n';
  }
  return out;
}

// A bash function name from a command's words: "mm-build ingest" -> "_mm_build_ingest".
std::string BashName(const std::string& words) {
  std::string name = "_" + words;
  for (char& c : name) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return name;
}

std::string Joined(const std::vector<std::string>& words, const std::string& separator) {
  std::string text;
  for (const std::string& w : words) text += (text.empty() ? "" : separator) + w;
  return text;
}

}  // namespace

std::string DispatchCompletion(const std::string& tool, const std::vector<std::string>& commands,
                               const std::string& default_command) {
  std::ostringstream out;
  out << BashName(tool) << "() {\n"
      << "  local cur=${COMP_WORDS[COMP_CWORD]}\n"
      << "  if ((COMP_CWORD == 1)) && [[ $cur != -* ]]; then\n"
      << "    COMPREPLY=($(compgen -W \"" << Joined(commands, " ") << "\" -- \"$cur\") $(compgen -f -- \"$cur\"))\n"
      << "    return\n"
      << "  fi\n"
      << "  case ${COMP_WORDS[1]} in\n";
  for (const std::string& c : commands) {
    if (c == default_command || c == "help") continue;
    std::string words = tool;
    words += ' ';
    words += c;
    out << "    " << c << ") " << BashName(words) << " ;;\n";
  }
  out << "    *) " << BashName(tool + " " + default_command) << " ;;\n"
      << "  esac\n"
      << "}\n"
      << "complete -o filenames -o bashdefault -F " << BashName(tool) << " " << tool << "\n";
  return out.str();
}

Progress::Progress(double plain_interval_s) : plain_interval_s_(plain_interval_s) {
  const char* term = std::getenv("TERM");
  const char* no_color = std::getenv("NO_COLOR");  // https://no-color.org: set and not empty
  terminal_ = isatty(STDERR_FILENO) != 0 && !(term != nullptr && std::string(term) == "dumb");
  no_color_ = no_color != nullptr && no_color[0] != '\0';
}

void Progress::Update(const std::string& line) {
  const auto now = std::chrono::steady_clock::now();
  if (terminal_) {
    std::cerr << "\r" << line;
    if (no_color_) {
      if (line.size() < last_width_) std::cerr << std::string(last_width_ - line.size(), ' ');
    } else {
      std::cerr << "\033[K";
    }
    std::cerr << std::flush;
    last_width_ = line.size();
    open_ = true;
    return;
  }
  last_line_ = line;
  pending_ = true;
  if (open_ && std::chrono::duration<double>(now - last_print_).count() < plain_interval_s_) return;
  std::cerr << line << "\n" << std::flush;
  pending_ = false;
  open_ = true;
  last_print_ = now;
}

void Progress::Done() {
  if (terminal_) {
    if (open_) std::cerr << "\n" << std::flush;
  } else if (pending_) {
    std::cerr << last_line_ << "\n" << std::flush;
  }
  open_ = pending_ = false;
  last_width_ = 0;
}

// ------------------------------------------------------------------------------------------------ values

std::optional<double> ToFiniteNumber(const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (text.empty() || used != text.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<std::vector<double>> ToNumbers(const std::string& text, int n) {
  std::vector<double> values;
  std::stringstream ss(text);
  std::string item;
  while (static_cast<int>(values.size()) < n && std::getline(ss, item, ',')) {
    const std::optional<double> v = ToFiniteNumber(item);
    if (!v) return std::nullopt;
    values.push_back(*v);
  }
  if (static_cast<int>(values.size()) != n || std::count(text.begin(), text.end(), ',') != n - 1) return std::nullopt;
  return values;
}

double ParseNumber(const std::string& option, const std::string& text) {
  const std::optional<double> v = ToFiniteNumber(text);
  if (!v) throw UsageError(option + ": expected a finite number, found \"" + text + "\"");
  return *v;
}

namespace {
std::string Integral(double v) { return std::to_string(static_cast<long long>(v)); }
}  // namespace

std::string IntegerRange::Phrase() const {
  // Bounds of a billion or more only keep values sane (and in the type's range): not worth saying.
  const bool no_min = min <= -1e9;
  const bool no_max = max >= 1e9;
  if (no_min && no_max) return "an integer";
  if (no_max) return "an integer >= " + Integral(min);
  if (no_min) return "an integer <= " + Integral(max);
  return "an integer in [" + Integral(min) + ", " + Integral(max) + "]";
}

std::optional<double> ToInteger(const std::string& text, const IntegerRange& range) {
  const std::optional<double> v = ToFiniteNumber(text);
  if (!v || *v != std::floor(*v) || *v < range.min || *v > range.max) return std::nullopt;
  return v;
}

// ------------------------------------------------------------------------------------------------ validators

namespace {
std::string Expected(const std::string& what, const std::string& text) {
  return "expected " + what + ", found \"" + text + "\"";
}
}  // namespace

CLI::Validator FiniteNumber() {
  return CLI::Validator(
      [](std::string& text) { return ToFiniteNumber(text) ? std::string() : Expected("a finite number", text); },
      "NUMBER", "finite number");
}

CLI::Validator Integer(const IntegerRange& range) {
  return CLI::Validator(
      [range](std::string& text) { return ToInteger(text, range) ? std::string() : Expected(range.Phrase(), text); },
      "INTEGER", "integer");
}

CLI::Validator NumberList(int n) {
  return CLI::Validator(
      [n](std::string& text) {
        return ToNumbers(text, n) ? std::string() : Expected(std::to_string(n) + " comma-separated numbers", text);
      },
      "NUMBERS", "numbers");
}

// ------------------------------------------------------------------------------------------------ help

namespace {

// "-o, --output FILE.png": the names of an option and the name of its value.
std::string OptionHead(const CLI::Option& option) {
  std::string head;
  for (const std::string& s : option.get_snames()) head += (head.empty() ? "-" : ", -") + s;
  for (const std::string& l : option.get_lnames()) head += (head.empty() ? "--" : ", --") + l;
  if (!option.get_option_text().empty()) head += " " + option.get_option_text();
  return head;
}

// The options --help and the man page list, by group in the table's order (positionals are in no group).
struct OptionGroup {
  std::string name;
  std::vector<const CLI::Option*> options;
};
std::vector<OptionGroup> OptionGroups(const CLI::App& app) {
  std::vector<OptionGroup> groups;
  for (const std::string& group : app.get_groups()) {
    const auto in_group = [&](const CLI::Option* o) {
      return o->nonpositional() && !group.empty() && o->get_group() == group;
    };
    std::vector<const CLI::Option*> options = app.get_options(in_group);
    if (!options.empty()) groups.push_back({group, std::move(options)});
  }
  return groups;
}

// The layout of the tools' help: usage, description, option groups, footer (see Parser).
class HelpFormatter : public CLI::Formatter {
 public:
  explicit HelpFormatter(std::string usage) : usage_(std::move(usage)) {}
  const std::string& usage() const { return usage_; }

  std::string make_help(const CLI::App* app, std::string, CLI::AppFormatMode) const override {
    std::ostringstream out;
    out << usage_ << "\n";
    if (!app->get_description().empty()) out << "\n" << app->get_description() << "\n";
    const std::vector<OptionGroup> groups = OptionGroups(*app);
    std::size_t column = 0;
    for (const OptionGroup& g : groups) {
      for (const CLI::Option* o : g.options) column = std::max(column, OptionHead(*o).size());
    }
    column = std::min<std::size_t>(column + 2, kMaxColumn);
    for (const OptionGroup& g : groups) {
      out << "\n" << g.name << ":\n";
      for (const CLI::Option* o : g.options) out << OptionLines(*o, column);
    }
    if (!app->get_footer().empty()) out << "\n" << app->get_footer() << "\n";
    out << "\nEnvironment:\n";
    for (const auto& e : kEnvironment)
      out << "  " << e[0] << std::string(20 - std::string(e[0]).size(), ' ') << e[1] << "\n";
    out << "\nSee also: " << SeeAlso(app->get_name(), ", ") << "; man " << PageName(app->get_name())
        << " (installed pages); README.md and docs/ in the sources.\n";
    return out.str();
  }

 private:
  static constexpr std::size_t kMaxColumn = 32;

  static std::string OptionLines(const CLI::Option& option, std::size_t column) {
    const std::string head = OptionHead(option);
    const std::string indent = "  " + std::string(column, ' ');
    std::string text = "  " + head;
    text += head.size() + 2 <= column ? std::string(column - head.size(), ' ') : "\n" + indent;
    std::stringstream help(option.get_description());
    std::string line;
    for (bool first = true; std::getline(help, line); first = false) text += (first ? "" : indent) + line + "\n";
    return text;
  }

  std::string usage_;
};

}  // namespace

// ------------------------------------------------------------------------------------------------ Parser

Parser::Parser(std::string command, std::string usage, std::string description, std::string footer, std::string prefix)
    : command_(std::move(command)),
      prefix_(std::move(prefix)),
      app_(std::make_unique<CLI::App>(description, command_)) {
  app_->formatter(std::make_shared<HelpFormatter>(std::move(usage)));
  app_->footer(std::move(footer));
  app_->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app_->set_help_flag();  // added after the other options (Parse), at the end of the last group
}

CLI::Option* Parser::Flag(const std::string& names, bool* target, const std::string& help) {
  return Flag(
      names, [target] { *target = true; }, help);
}

CLI::Option* Parser::Flag(const std::string& names, std::function<void()> on, const std::string& help) {
  return app_->add_flag_callback(names, std::move(on), help)->group(group_);
}

CLI::Option* Parser::Text(const std::string& names, std::string* target, const std::string& value,
                          const std::string& help) {
  return Add(names, value, help, [target](const std::string& text) { *target = text; });
}

CLI::Option* Parser::Positionals(const std::string& name, std::vector<std::string>* target) {
  return app_->add_option(name, *target)->group("")->take_all();
}

CLI::Option* Parser::Numbers(const std::string& names, int n, std::function<void(const std::vector<double>&)> set,
                             const std::string& value, const std::string& help) {
  return Add(names, value, help, [n, set](const std::string& text) { set(*ToNumbers(text, n)); })->check(NumberList(n));
}

CLI::Option* Parser::List(const std::string& names, std::vector<std::string>* target, const std::string& value,
                          const std::string& help) {
  const auto add = [target](const std::vector<std::string>& occurrences) {
    for (const std::string& occurrence : occurrences) {
      std::stringstream list(occurrence);
      std::string item;
      while (std::getline(list, item, ',')) {
        if (!item.empty()) target->push_back(item);
      }
    }
  };
  return app_->add_option_function<std::vector<std::string>>(names, add, help)
      ->option_text(value)
      ->group(group_)
      ->take_all();
}

CLI::Option* Parser::Add(const std::string& names, const std::string& value, const std::string& help,
                         std::function<void(const std::string&)> set) {
  return app_->add_option_function<std::string>(names, set, help)->option_text(value)->group(group_);
}

// Each option that takes a value is joined with the next argument ("--pitch=-.5"), so that CLI11 takes it
// whatever it looks like, as the tools always did; the last one without a value is a missing value.
std::vector<std::string> Parser::JoinValues(const std::vector<std::string>& args) const {
  std::vector<std::string> joined;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    const CLI::Option* option =
        arg.size() >= 2 && arg[0] == '-' && arg != "--" ? app_->get_option_no_throw(arg) : nullptr;
    if (arg == "--") {
      joined.insert(joined.end(), args.begin() + static_cast<std::ptrdiff_t>(i), args.end());
      break;
    }
    if (option == nullptr || option->get_items_expected_max() == 0) {
      joined.push_back(arg);
      continue;
    }
    if (i + 1 >= args.size()) Fail(arg + ": missing value");
    const std::string name = option->get_lnames().empty() ? arg : "--" + option->get_lnames().front();
    joined.push_back(name.rfind("--", 0) == 0 ? name + "=" + args[++i] : name + args[++i]);
  }
  return joined;
}

void Parser::AddHelpFlag() {
  if (app_->get_help_ptr() != nullptr) return;
  std::string group = group_;  // the last group listed (positionals have none)
  for (const std::string& g : app_->get_groups()) {
    if (!g.empty()) group = g;
  }
  app_->add_flag("--version", "print the version and the git commit this tool was built from")->group(group);
  app_->set_help_flag("-h,--help", "show this help")->group(group);
}

std::string Parser::FunctionName() const {
  const std::string tool = command_.substr(0, command_.find(' '));
  if (prefix_.empty()) return BashName(tool);
  const std::string sub = prefix_.substr(0, prefix_.find(':'));
  return BashName(tool + " " + sub);
}

std::string Parser::Completion() {
  AddHelpFlag();
  std::vector<std::string> names, with_values;
  for (const CLI::Option* o : app_->get_options([](const CLI::Option* o) { return o->nonpositional(); })) {
    std::vector<std::string> option_names;
    for (const std::string& l : o->get_lnames()) option_names.push_back("--" + l);
    for (const std::string& s : o->get_snames()) option_names.push_back("-" + s);
    names.insert(names.end(), option_names.begin(), option_names.end());
    if (o->get_items_expected_max() > 0)
      with_values.insert(with_values.end(), option_names.begin(), option_names.end());
  }
  const std::string tool = command_.substr(0, command_.find(' '));
  std::ostringstream out;
  out << "# bash completion for " << command_ << ", generated from its option table (" << command_
      << " --completion bash)\n"
      << FunctionName() << "() {\n"
      << "  local cur=${COMP_WORDS[COMP_CWORD]} prev=${COMP_WORDS[COMP_CWORD-1]}\n";
  if (!with_values.empty()) {
    out << "  case $prev in\n"
        << "    " << Joined(with_values, "|") << ")\n"
        << "      COMPREPLY=($(compgen -f -- \"$cur\"))\n"
        << "      return\n"
        << "      ;;\n"
        << "  esac\n";
  }
  out << "  if [[ $cur == -* ]]; then\n"
      << "    COMPREPLY=($(compgen -W \"" << Joined(names, " ") << "\" -- \"$cur\"))\n"
      << "  else\n"
      << "    COMPREPLY=($(compgen -f -- \"$cur\"))\n"
      << "  fi\n"
      << "}\n";
  if (prefix_.empty()) out << "complete -o filenames -o bashdefault -F " << FunctionName() << " " << tool << "\n";
  return out.str();
}

bool Parser::Parse(const std::vector<std::string>& args) {
  AddHelpFlag();
  if (args.size() == 1 && args[0] == "--man") {
    std::cout << ManPage();
    return false;
  }
  if (args.size() == 2 && args[0] == "--completion") {
    if (args[1] != "bash") Fail("--completion: expected \"bash\", found \"" + args[1] + "\"");
    std::cout << Completion();
    return false;
  }
  std::vector<std::string> reversed = JoinValues(args);
  std::reverse(reversed.begin(), reversed.end());
  try {
    app_->parse(reversed);
  } catch (const CLI::CallForHelp&) {
    std::cout << Help();
    return false;
  } catch (const CLI::ExtrasError&) {
    const std::vector<std::string> extras = app_->remaining();
    const std::string first = extras.empty() ? std::string("?") : extras.front();
    Fail(first.size() > 1 && first[0] == '-' ? "unknown option " + first : "unexpected argument \"" + first + "\"");
  } catch (const CLI::ValidationError& e) {
    Fail(e.what());  // "--name: expected ..., found \"TEXT\""
  } catch (const CLI::ParseError& e) {
    std::string message = e.what();
    std::replace(message.begin(), message.end(), '\n', ' ');
    Fail(message);
  }
  if (app_->get_option("--version")->count() > 0) {
    std::cout << VersionLine(command_) << "\n";
    return false;
  }
  return true;
}

std::string Parser::Help() {
  AddHelpFlag();
  return app_->help();
}

std::string Parser::ManPage() {
  AddHelpFlag();
  // A sub-command's page is named after it even where its messages point to the tool's help ("build: ").
  std::string page_command = command_;
  if (!prefix_.empty() && command_.find(' ') == std::string::npos) {
    page_command += " " + prefix_.substr(0, prefix_.find(':'));
  }
  const std::string page = PageName(page_command);
  std::string upper = page;
  for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  std::ostringstream out;
  out << ".\\\" generated by " << page_command << " --man from its option table\n"
      << ".TH " << upper << " 1 \"\" \"reanimate " << ToolkitVersion() << "\" \"reanimate manual\"\n"
      << ".ad l\n.nh\n";  // ragged right, no hyphenation: option names and paths stay whole
  // NAME: the description's first sentence.
  const std::string description = app_->get_description();
  std::string summary = description.substr(0, description.find("\n\n"));
  std::replace(summary.begin(), summary.end(), '\n', ' ');
  if (const std::size_t stop = summary.find(". "); stop != std::string::npos) summary = summary.substr(0, stop);
  if (!summary.empty() && summary.back() == '.') summary.pop_back();
  // whatis(1) wants a short line: a long sentence ends before its first parenthesis or clause past 30
  // characters.
  if (summary.size() > 72) {
    std::size_t cut = std::string::npos;
    for (const char* mark : {" (", ", ", ": ", " with ", " from "}) {
      const std::size_t at = summary.find(mark, 30);
      if (at != std::string::npos && at < cut) cut = at;
    }
    if (cut != std::string::npos && cut <= 72) summary = summary.substr(0, cut);
  }
  out << ".SH NAME\n" << Roff(page) << " \\- " << Roff(summary) << "\n";
  const HelpFormatter* formatter = dynamic_cast<const HelpFormatter*>(app_->get_formatter().get());
  std::string usage = formatter != nullptr ? formatter->usage() : command_;
  if (usage.rfind("Usage: ", 0) == 0) usage = usage.substr(7);
  out << ".SH SYNOPSIS\n.nf\n" << Roff(usage) << "\n.fi\n";
  if (!description.empty()) out << ".SH DESCRIPTION\n.nf\n" << Roff(description) << "\n.fi\n";
  out << ".SH OPTIONS\n";
  for (const OptionGroup& g : OptionGroups(*app_)) {
    out << ".SS " << Roff(g.name) << "\n";
    for (const CLI::Option* o : g.options) {
      std::string names;
      for (const std::string& n : o->get_snames())
        names += (names.empty() ? "" : ", ") + ("\\fB\\-" + Roff(n) + "\\fR");
      for (const std::string& n : o->get_lnames()) {
        names += (names.empty() ? "" : ", ") + ("\\fB\\-\\-" + Roff(n) + "\\fR");
      }
      if (!o->get_option_text().empty()) names += " \\fI" + Roff(o->get_option_text()) + "\\fR";
      out << ".TP\n" << names << "\n" << Roff(o->get_description()) << "\n";
    }
  }
  // The footer: its "Exit status:" sentence is the EXIT STATUS section, the rest NOTES.
  std::string footer = app_->get_footer(), exit_status;
  if (const std::size_t at = footer.find("Exit status: "); at != std::string::npos) {
    const std::size_t end = footer.find('\n', at);
    exit_status = footer.substr(at + 13, end == std::string::npos ? std::string::npos : end - at - 13);
    footer.erase(at, end == std::string::npos ? std::string::npos : end - at + 1);
  }
  while (!footer.empty() && std::isspace(static_cast<unsigned char>(footer.back()))) footer.pop_back();
  out << ".SH EXIT STATUS\n"
      << Roff(exit_status.empty() ? "0 on success, 1 on bad input or a failed run, 2 on bad usage." : exit_status)
      << "\nErrors are one line on standard error, naming the file or option.\n";
  if (!footer.empty()) out << ".SH NOTES\n.nf\n" << Roff(footer) << "\n.fi\n";
  out << ".SH ENVIRONMENT\n";
  for (const auto& e : kEnvironment) out << ".TP\n.B " << e[0] << "\n" << Roff(e[1]) << "\n";
  out << ".SH SEE ALSO\n" << Roff(SeeAlso(page_command, ", ")) << "\n";
  return out.str();
}

}  // namespace mm::cli
