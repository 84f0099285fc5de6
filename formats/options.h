// The one convention for options structs (builder, runtime and tools alike): every struct has
// `void Check() const`, which throws OptionsError with one line naming the struct, the field, its value
// and the rule it breaks, e.g. "ScannerOptions.rows = 4: must be >= 8" (docs/ERRORS.md). Written with
// OptionChecker:
//
//   void ScannerOptions::Check() const {
//     const OptionChecker check("ScannerOptions");
//     check.Require(rows >= 8, "rows", rows, "must be >= 8");
//     check.Nested("noise", noise);  // a nested struct's own Check()
//   }
#pragma once

#include <sstream>
#include <string>
#include <utility>

#include "formats/error.h"

namespace mm {

class OptionChecker {
 public:
  explicit OptionChecker(std::string owner) : owner_(std::move(owner)) {}

  // Throws "OWNER.FIELD = VALUE: RULE" unless `ok`.
  template <typename T>
  void Require(bool ok, const char* field, const T& value, const std::string& rule) const {
    if (!ok) Reject(field, value, rule);
  }

  template <typename T>
  [[noreturn]] void Reject(const char* field, const T& value, const std::string& rule) const {
    std::ostringstream out;
    out << owner_ << "." << field << " = " << value << ": " << rule;
    throw OptionsError(out.str());
  }

  // Runs a nested options struct's Check(); its message is prefixed with "OWNER.FIELD: ".
  template <typename NestedOptions>
  void Nested(const char* field, const NestedOptions& nested) const {
    try {
      nested.Check();
    } catch (const OptionsError& e) {
      throw OptionsError(owner_ + "." + field + ": " + e.what());
    }
  }

 private:
  std::string owner_;
};

// The message Check() throws, or "" when the options are valid (for tests and for callers that report
// several problems at once).
template <typename Options>
std::string OptionsProblem(const Options& options) {
  try {
    options.Check();
    return {};
  } catch (const OptionsError& e) {
    return e.what();
  }
}

}  // namespace mm
