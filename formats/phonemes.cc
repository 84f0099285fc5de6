#include "formats/phonemes.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/schema.h"

namespace mm {

namespace {

const nlohmann::json& Schema() { return EmbeddedSchema("phonemes"); }

// A short, printable excerpt of untrusted text for error messages (binary bytes as \xNN).
std::string Excerpt(const std::string& text, std::size_t max_chars = 40) {
  std::string out = "\"";
  for (std::size_t i = 0; i < text.size() && i < max_chars; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c == '\t') {
      out += "<TAB>";
    } else if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      static const char* kHex = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (text.size() > max_chars) out += "...";
  return out + "\"";
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t pos = s.find(sep, start);
    parts.push_back(s.substr(start, pos == std::string::npos ? std::string::npos : pos - start));
    if (pos == std::string::npos) return parts;
    start = pos + 1;
  }
}

std::string Trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return "";
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool AllDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// "MAJOR.MINOR" with decimal digits only.
bool ParseVersion(const std::string& text, int* major, int* minor) {
  const auto dot = text.find('.');
  if (dot == std::string::npos) return false;
  const std::string a = text.substr(0, dot), b = text.substr(dot + 1);
  if (!AllDigits(a) || !AllDigits(b) || a.size() > 6 || b.size() > 6) return false;
  *major = std::stoi(a);
  *minor = std::stoi(b);
  return true;
}

std::string SupportedVersion() { return std::to_string(Schema()["version"]["major"].get<int>()) + ".x"; }

// The schema's "time_ms" syntax: digits, optionally '.' and digits.
bool ParseTimeMs(const std::string& cell, double* value) {
  const auto dot = cell.find('.');
  const std::string whole = cell.substr(0, dot);
  if (!AllDigits(whole)) return false;
  if (dot != std::string::npos && !AllDigits(cell.substr(dot + 1))) return false;
  const auto result = std::from_chars(cell.data(), cell.data() + cell.size(), *value);
  return result.ec == std::errc() && result.ptr == cell.data() + cell.size() && std::isfinite(*value);
}

std::string FormatNumber(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value + 0.0);  // + 0.0: no "-0"
  return std::string(buffer, result.ptr);
}

std::string ColumnList() {
  std::string s;
  for (const auto& column : Schema()["tsv"]["columns"]) {
    s += (s.empty() ? "" : "<TAB>") + column["name"].get<std::string>();
  }
  return s;
}

// One row's values by column name, for the schema's rules.
double FieldOf(const TimedPhoneme& p, const std::string& column) {
  if (column == "start_ms") return p.start_ms;
  if (column == "end_ms") return p.end_ms;
  throw std::logic_error("phonemes.schema.json names an unknown numeric column " + column);
}

// Checks each row against the column types and the rules of the schema. item_names[i] names row i.
void CheckRows(const std::vector<TimedPhoneme>& rows, const std::vector<std::string>& item_names,
               const std::string& source) {
  const nlohmann::json& tsv = Schema()["tsv"];
  const std::size_t min_rows = tsv["min_rows"].get<std::size_t>();
  if (rows.size() < min_rows) {
    throw FormatError(source, "rows", "at least " + std::to_string(min_rows) + " phoneme", "none");
  }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (const auto& column : tsv["columns"]) {
      const std::string name = column["name"].get<std::string>();
      const std::string type = column["type"].get<std::string>();
      const std::string item = item_names[i] + ": " + name;
      if (type == "time_ms") {
        const double v = FieldOf(rows[i], name);
        if (!std::isfinite(v) || v < 0) {
          throw FormatError(source, item, "a finite, non-negative time in ms", FormatNumber(v));
        }
      } else if (type == "label") {
        const std::string& label = rows[i].phoneme;
        if (label.empty() || label.find_first_of("\t\r\n") != std::string::npos) {
          throw FormatError(source, item, "a non-empty label without tab or line break", Excerpt(label));
        }
      } else {
        throw std::logic_error("phonemes.schema.json: unknown column type " + type);
      }
    }
    for (const auto& rule : tsv["rules"]) {
      std::string right = rule["right"].get<std::string>();
      const bool previous = right.rfind("previous ", 0) == 0;
      if (previous) right = right.substr(9);
      if (previous && i == 0) continue;
      const double lhs = FieldOf(rows[i], rule["left"].get<std::string>());
      const double rhs = FieldOf(rows[previous ? i - 1 : i], right);
      if (rule["op"].get<std::string>() != ">=") throw std::logic_error("phonemes.schema.json: unknown op");
      if (!(lhs >= rhs)) {
        throw FormatError(source, item_names[i], rule["name"].get<std::string>() + " (rows in time order)",
                          rule["left"].get<std::string>() + " = " + FormatNumber(lhs) + ", " +
                              rule["right"].get<std::string>() + " = " + FormatNumber(rhs));
      }
    }
  }
}

// ------------------------------------------------------------------------------------------------ TSV

std::vector<TimedPhoneme> ParseTsv(const std::string& text, const std::string& path) {
  std::vector<std::string> lines = Split(text, '\n');
  for (std::string& line : lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
  }
  while (!lines.empty() && lines.back().empty()) lines.pop_back();
  const nlohmann::json& tsv = Schema()["tsv"];
  std::size_t next = 0;
  const std::string version_key = tsv["version_line"]["name"].get<std::string>();
  if (!lines.empty() && !lines[0].empty() && lines[0][0] == '#') {
    const std::string& line = lines[0];
    int major = 0, minor = 0;
    if (line.rfind(version_key + " ", 0) != 0 || !ParseVersion(line.substr(version_key.size() + 1), &major, &minor)) {
      throw FormatError(path, "line 1: version line", "\"" + version_key + " MAJOR.MINOR\"", Excerpt(line));
    }
    if (major != Schema()["version"]["major"].get<int>()) {
      throw FormatError(path, "line 1: version", "version " + SupportedVersion(),
                        std::to_string(major) + "." + std::to_string(minor));
    }
    next = 1;
  }
  const nlohmann::json& columns = tsv["columns"];
  if (next >= lines.size()) {
    throw FormatError(path, "line " + std::to_string(next + 1) + ": header", "\"" + ColumnList() + "\"", "end of file");
  }
  std::vector<std::string> header = Split(lines[next], '\t');
  bool header_ok = header.size() == columns.size();
  for (std::size_t c = 0; header_ok && c < columns.size(); ++c) header_ok = header[c] == columns[c]["name"];
  if (!header_ok) {
    throw FormatError(path, "line " + std::to_string(next + 1) + ": header", "\"" + ColumnList() + "\"",
                      Excerpt(lines[next]));
  }
  std::vector<TimedPhoneme> rows;
  std::vector<std::string> items;
  for (std::size_t l = next + 1; l < lines.size(); ++l) {
    const std::string item = "line " + std::to_string(l + 1);
    const std::vector<std::string> cells = Split(lines[l], '\t');
    if (cells.size() != columns.size()) {
      throw FormatError(
          path, item, std::to_string(columns.size()) + " tab-separated values (" + ColumnList() + ")",
          lines[l].empty() ? std::string("an empty line") : std::to_string(cells.size()) + " in " + Excerpt(lines[l]));
    }
    TimedPhoneme row;
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const std::string name = columns[c]["name"].get<std::string>();
      if (columns[c]["type"] == "time_ms") {
        double value = 0;
        if (!ParseTimeMs(cells[c], &value)) {
          throw FormatError(path, item + ": " + name, "a non-negative integer or decimal number of ms",
                            Excerpt(cells[c]));
        }
        if (name == "start_ms") row.start_ms = value;
        if (name == "end_ms") row.end_ms = value;
      } else if (name == "phoneme") {
        row.phoneme = cells[c];
      }
    }
    rows.push_back(row);
    items.push_back(item);
  }
  CheckRows(rows, items, path);
  return rows;
}

// ------------------------------------------------------------------------------------------- TextGrid

void AppendUtf8(std::uint32_t cp, std::string* out) {
  if (cp < 0x80) {
    out->push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    out->push_back(static_cast<char>(0xc0 | (cp >> 6)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  } else if (cp < 0x10000) {
    out->push_back(static_cast<char>(0xe0 | (cp >> 12)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  } else {
    out->push_back(static_cast<char>(0xf0 | (cp >> 18)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3f)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3f)));
  }
}

// Praat writes UTF-16 with a byte order mark when a text is not ASCII.
std::string Utf16ToUtf8(const std::string& bytes, bool big_endian, const std::string& path) {
  std::string out;
  const std::size_t n = bytes.size() / 2;
  auto unit = [&](std::size_t i) -> std::uint32_t {
    const auto a = static_cast<unsigned char>(bytes[2 * i]), b = static_cast<unsigned char>(bytes[2 * i + 1]);
    return big_endian ? (a << 8 | b) : (b << 8 | a);
  };
  for (std::size_t i = 1; i < n; ++i) {  // unit 0 is the byte order mark
    std::uint32_t cp = unit(i);
    if (cp >= 0xd800 && cp < 0xdc00) {
      if (i + 1 >= n || unit(i + 1) < 0xdc00 || unit(i + 1) >= 0xe000) {
        throw FormatError(path, "text", "valid UTF-16", "an unpaired surrogate at byte " + std::to_string(2 * i));
      }
      cp = 0x10000 + ((cp - 0xd800) << 10) + (unit(i + 1) - 0xdc00);
      ++i;
    }
    AppendUtf8(cp, &out);
  }
  return out;
}

struct Token {
  enum Kind { kString, kNumber, kFlag } kind = kString;
  std::string text;
  double number = 0;
  int line = 0;
};

std::string DescribeToken(const Token& t) {
  switch (t.kind) {
    case Token::kString:
      return "the string " + Excerpt(t.text);
    case Token::kNumber:
      return "the number " + t.text;
    case Token::kFlag:
      return "the flag " + t.text;
  }
  return "?";
}

// Both TextGrid text forms reduce to one sequence of values: strings, numbers and <flags>. Labels
// ("xmin =", "intervals: size ="), "[n]" indices and '!' comments are skipped.
std::vector<Token> Tokenize(const std::string& text, const std::string& path) {
  std::vector<Token> tokens;
  int line = 1;
  std::size_t i = 0;
  const std::size_t n = text.size();
  auto is_alpha = [](char c) { return std::isalpha(static_cast<unsigned char>(c)) || c == '_'; };
  auto is_digit = [](char c) { return c >= '0' && c <= '9'; };
  while (i < n) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      ++i;
    } else if (std::isspace(static_cast<unsigned char>(c)) || c == '=' || c == ':') {
      ++i;
    } else if (c == '!') {
      while (i < n && text[i] != '\n') ++i;
    } else if (c == '[') {
      const std::size_t close = text.find(']', i);
      if (close == std::string::npos) {
        throw FormatError(path, "line " + std::to_string(line), "a closing ']'", "end of file (truncated?)");
      }
      i = close + 1;
    } else if (c == '"') {
      Token t{Token::kString, "", 0, line};
      ++i;
      bool closed = false;
      while (i < n) {
        if (text[i] == '"') {
          if (i + 1 < n && text[i + 1] == '"') {
            t.text += '"';
            i += 2;
            continue;
          }
          ++i;
          closed = true;
          break;
        }
        if (text[i] == '\n') ++line;
        t.text += text[i++];
      }
      if (!closed) {
        throw FormatError(path, "line " + std::to_string(t.line), "a closing '\"' of the string",
                          "end of file (truncated?)");
      }
      tokens.push_back(t);
    } else if (c == '<') {
      const std::size_t close = text.find('>', i);
      if (close == std::string::npos || text.find('\n', i) < close) {
        throw FormatError(path, "line " + std::to_string(line), "a flag like <exists>", Excerpt(text.substr(i, 20)));
      }
      tokens.push_back(Token{Token::kFlag, text.substr(i, close - i + 1), 0, line});
      i = close + 1;
    } else if (text.compare(i, 13, "--undefined--") == 0) {
      tokens.push_back(Token{Token::kNumber, "--undefined--", NAN, line});
      i += 13;
    } else if (is_digit(c) || c == '-' || c == '+' || c == '.') {
      std::size_t j = i + 1;
      while (j < n && (is_digit(text[j]) || text[j] == '.' || text[j] == 'e' || text[j] == 'E' ||
                       ((text[j] == '-' || text[j] == '+') && (text[j - 1] == 'e' || text[j - 1] == 'E')))) {
        ++j;
      }
      // A number runs into the next delimiter: "0.5s" is not a number followed by a skipped label.
      while (j < n && (is_alpha(text[j]) || is_digit(text[j]))) ++j;
      const std::string word = text.substr(i, j - i);
      Token t{Token::kNumber, word, 0, line};
      const char* begin = word.data() + (word[0] == '+' ? 1 : 0);
      const auto result = std::from_chars(begin, word.data() + word.size(), t.number);
      if (result.ec != std::errc() || result.ptr != word.data() + word.size()) {
        throw FormatError(path, "line " + std::to_string(line), "a number", Excerpt(word));
      }
      tokens.push_back(t);
      i = j;
    } else if (is_alpha(c)) {
      std::size_t j = i;
      while (j < n && (is_alpha(text[j]) || is_digit(text[j]) || text[j] == '?')) ++j;
      const std::string word = Lower(text.substr(i, j - i));
      // Not-a-number spellings become numbers so that the finiteness check names them.
      if (word == "nan" || word == "inf" || word == "infinity") {
        tokens.push_back(Token{Token::kNumber, text.substr(i, j - i), word == "nan" ? NAN : INFINITY, line});
      }
      i = j;
    } else {
      throw FormatError(path, "line " + std::to_string(line), "TextGrid text (labels, numbers, \"strings\")",
                        "the character " + Excerpt(std::string(1, c)));
    }
  }
  return tokens;
}

class TextGridReader {
 public:
  TextGridReader(std::vector<Token> tokens, std::string path) : tokens_(std::move(tokens)), path_(std::move(path)) {}

  // Reads one record (a list of fields of the schema) into name -> token.
  std::map<std::string, Token> ReadRecord(const nlohmann::json& fields, const std::string& context) {
    std::map<std::string, Token> values;
    for (const auto& field : fields) {
      const std::string name = field["name"].get<std::string>();
      if (field.contains("only_if")) {
        // "KEY is VALUE": the field is present only when the earlier KEY of this record has VALUE.
        const std::string cond = field["only_if"].get<std::string>();
        const auto is = cond.find(" is ");
        const auto it = values.find(cond.substr(0, is));
        if (it == values.end() || it->second.text != cond.substr(is + 4)) continue;
      }
      const std::string item = context + name;
      const std::string type = field["type"].get<std::string>();
      if (next_ >= tokens_.size()) {
        throw FormatError(path_, item, "a " + type + " value", "end of file (truncated?)");
      }
      const Token& t = tokens_[next_++];
      const std::string at = item + " (line " + std::to_string(t.line) + ")";
      if (type == "string" && t.kind != Token::kString) throw FormatError(path_, at, "a \"string\"", DescribeToken(t));
      if (type == "flag" && t.kind != Token::kFlag) throw FormatError(path_, at, "a <flag>", DescribeToken(t));
      if (type == "number" || type == "count") {
        if (t.kind != Token::kNumber) throw FormatError(path_, at, "a number", DescribeToken(t));
        if (!std::isfinite(t.number)) throw FormatError(path_, at, "a finite number", t.text);
        if (type == "count" && (t.number < 0 || t.number != std::floor(t.number) || t.number > 1e8)) {
          throw FormatError(path_, at, "a count (a non-negative integer)", t.text);
        }
      }
      if (field.contains("allowed")) {
        bool ok = false;
        std::string list;
        for (const auto& a : field["allowed"]) {
          ok = ok || a.get<std::string>() == t.text;
          list += (list.empty() ? "" : " or ") + std::string("\"") + a.get<std::string>() + "\"";
        }
        if (!ok) throw FormatError(path_, at, list, DescribeToken(t));
      }
      values[name] = t;
    }
    return values;
  }

  bool AtEnd() const { return next_ >= tokens_.size(); }
  const Token& Peek() const { return tokens_[next_]; }

 private:
  std::vector<Token> tokens_;
  std::size_t next_ = 0;
  std::string path_;
};

struct Tier {
  std::string cls, name;
  std::vector<TimedPhoneme> intervals;  // non-empty ones, in ms
  std::vector<std::string> items;
};

// Seconds to ms, rounded to 1 microsecond so that "0.011" s gives exactly the double 11.0 (Praat writes up
// to 17 significant digits; a microsecond is far below any audio or video frame).
double SecondsToMs(double seconds, double factor) { return std::round(seconds * factor * 1000.0) / 1000.0; }

std::vector<TimedPhoneme> ParseTextGrid(const std::string& text, const std::string& path) {
  const nlohmann::json& tg = Schema()["textgrid"];
  TextGridReader reader(Tokenize(text, path), path);
  const auto file = reader.ReadRecord(tg["file"], "");
  const double factor = tg["seconds_to_ms"].get<double>();
  std::vector<Tier> tiers;
  const auto size = file.find("size");
  const int tier_count = size == file.end() ? 0 : static_cast<int>(size->second.number);
  for (int k = 0; k < tier_count; ++k) {
    const std::string context = "item [" + std::to_string(k + 1) + "]: ";
    const auto header = reader.ReadRecord(tg["tier"], context);
    Tier tier;
    tier.cls = header.at("class").text;
    tier.name = header.at("name").text;
    const nlohmann::json* element = nullptr;
    for (const auto& e : tg["tier_elements"]) {
      if (e["name"] == tier.cls) element = &e;
    }
    if (element == nullptr) throw std::logic_error("phonemes.schema.json: no tier_elements entry for " + tier.cls);
    const std::string element_name = (*element)["element"].get<std::string>();
    const std::string count_key = (*element)["count"].get<std::string>();
    const int count = static_cast<int>(header.at(count_key).number);
    const std::string plural = count_key.substr(0, count_key.find(':'));
    for (int e = 0; e < count; ++e) {
      const std::string item = context + plural + " [" + std::to_string(e + 1) + "]: ";
      const auto values = reader.ReadRecord(tg[element_name], item);
      if (element_name != "interval") continue;
      const Token& xmin = values.at("xmin");
      const Token& xmax = values.at("xmax");
      if (xmax.number < xmin.number) {
        throw FormatError(path, item + "xmax (line " + std::to_string(xmax.line) + ")", "xmax >= xmin = " + xmin.text,
                          xmax.text);
      }
      const std::string label = Trim(values.at("text").text);
      if (label.empty() && tg["skip_empty_intervals"].get<bool>()) continue;
      tier.intervals.push_back(TimedPhoneme{SecondsToMs(xmin.number, factor), SecondsToMs(xmax.number, factor), label});
      tier.items.push_back(item.substr(0, item.size() - 2) + " (line " + std::to_string(xmin.line) + ")");
    }
    tiers.push_back(std::move(tier));
  }
  if (!reader.AtEnd()) {
    throw FormatError(path, "line " + std::to_string(reader.Peek().line),
                      "end of file after " + std::to_string(tier_count) + " tiers", DescribeToken(reader.Peek()));
  }
  const Tier* chosen = nullptr;
  for (const auto& preferred : tg["preferred_tiers"]) {
    for (const Tier& tier : tiers) {
      if (chosen == nullptr && tier.cls == "IntervalTier" && Lower(tier.name) == Lower(preferred["name"])) {
        chosen = &tier;
      }
    }
  }
  for (const Tier& tier : tiers) {
    if (chosen == nullptr && tier.cls == "IntervalTier") chosen = &tier;
  }
  if (chosen == nullptr) {
    throw FormatError(path, "tiers", "an IntervalTier",
                      std::to_string(tiers.size()) + " tiers, none of them an IntervalTier");
  }
  CheckRows(chosen->intervals, chosen->items, path);
  return chosen->intervals;
}

std::vector<TimedPhoneme> Parse(const std::string& path) {
  std::string text = ReadFileBytes(path);
  if (text.size() >= 2 && ((text[0] == '\xfe' && text[1] == '\xff') || (text[0] == '\xff' && text[1] == '\xfe'))) {
    text = Utf16ToUtf8(text, text[0] == '\xfe', path);
  } else if (text.rfind("\xef\xbb\xbf", 0) == 0) {
    text = text.substr(3);
  }
  const std::string start = text.substr(
      text.find_first_not_of(" \t\r\n") == std::string::npos ? text.size() : text.find_first_not_of(" \t\r\n"));
  if (start.rfind("File type", 0) == 0) return ParseTextGrid(text, path);
  const std::string first_column = Schema()["tsv"]["columns"][0]["name"].get<std::string>();
  if (text.rfind("#", 0) == 0 || text.rfind(first_column, 0) == 0) return ParseTsv(text, path);
  throw FormatError(path, "content",
                    "a phoneme TSV (first line \"" + Schema()["tsv"]["version_line"]["name"].get<std::string>() +
                        " 1.0\" or \"" + ColumnList() + "\") or a Praat TextGrid (\"File type = \"ooTextFile\"\")",
                    Excerpt(text.substr(0, text.find('\n'))));
}

}  // namespace

std::vector<TimedPhoneme> ReadPhonemes(const std::string& path) { return Parse(path); }

void ValidatePhonemes(const std::string& path) { (void)Parse(path); }

void ValidatePhonemes(const std::vector<TimedPhoneme>& phonemes, const std::string& source) {
  std::vector<std::string> items;
  for (std::size_t i = 0; i < phonemes.size(); ++i) items.push_back("row " + std::to_string(i + 1));
  CheckRows(phonemes, items, source);
}

void WritePhonemesTsv(const std::vector<TimedPhoneme>& phonemes, const std::string& path) {
  ValidatePhonemes(phonemes, path);
  static_assert(kPhonemesMajor == 1, "a new major version writes its version line");
  std::string text;
  std::string header;
  for (const auto& column : Schema()["tsv"]["columns"]) {
    header += (header.empty() ? "" : "\t") + column["name"].get<std::string>();
  }
  text += header + "\n";
  for (const TimedPhoneme& p : phonemes) {
    text += FormatNumber(p.start_ms) + "\t" + FormatNumber(p.end_ms) + "\t" + p.phoneme + "\n";
  }
  WriteFileAtomically(path, text);
}

nlohmann::json SummarizePhonemes(const std::vector<TimedPhoneme>& phonemes) {
  nlohmann::json j;
  j["format"] = kPhonemesFormat;
  j["count"] = phonemes.size();
  if (phonemes.empty()) return j;
  j["start_ms"] = phonemes.front().start_ms;
  j["end_ms"] = phonemes.back().end_ms;
  double voiced = 0;
  std::vector<std::string> labels;
  for (const TimedPhoneme& p : phonemes) {
    voiced += p.end_ms - p.start_ms;
    if (std::find(labels.begin(), labels.end(), p.phoneme) == labels.end()) labels.push_back(p.phoneme);
  }
  j["labelled_ms"] = voiced;
  j["distinct_phonemes"] = labels;
  return j;
}

}  // namespace mm
