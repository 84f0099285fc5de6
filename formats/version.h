// The toolkit's version and the git commit this build was made from (tools' --version, model files'
// provenance). GitCommit() is defined in a source generated at build time (cmake/GitCommit.cmake): a new
// commit recompiles that one file only.
#pragma once

namespace mm {

// The toolkit version, "0.1.0" (the project version of the top-level CMakeLists.txt).
const char* ToolkitVersion();

// The commit of the checkout this library was built from: 40 hex digits, "-dirty" appended when tracked
// files differed from it at build time; "unknown" when the sources were not a git checkout.
const char* GitCommit();

}  // namespace mm
