// Machine-readable format descriptions (schemas/*.schema.json, embedded into the library at build time)
// and the generic HDF5 checker that walks them. The schema documents in schemas/*.md describe the same
// items; tests/formats/schema_docs_test.cc keeps the two from drifting apart.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "formats/hdf5_io.h"

namespace mm {

// Names: "model", "fit", "scan", "landmarks", "phonemes". Throws std::out_of_range for an unknown name.
const nlohmann::json& EmbeddedSchema(const std::string& name);
std::vector<std::string> EmbeddedSchemaNames();

// Symbolic extents bound while checking ("N" = number of vertices, ...).
using SchemaDims = std::map<std::string, std::int64_t>;

struct SchemaCheckOptions {
  // Node paths are prefixed with this (e.g. "/expression" for a block schema reused per model part).
  std::string path_prefix;
  // Check the values of "finite", "min", "max" (reads the data).
  bool check_values = true;
};

// Checks every node listed in schema["hdf5"]["nodes"]: presence (required, required_if, unless), kind,
// dtype, shape (with symbols bound consistently in `dims`), string enums, attributes, and values.
// Throws FormatError naming the first violation.
void CheckHdf5AgainstSchema(const h5::File& file, const nlohmann::json& nodes, SchemaDims* dims,
                            const SchemaCheckOptions& options = {});

// The first check of a versioned HDF5 file (before anything else: a newer major may have another layout,
// so its items must not be reported as missing or mistyped): /format is a string dataset equal to
// `format` (`description` words it for messages, e.g. "(a track file)"; a value in `other_formats` gets its
// hint, e.g. "mm-fit" -> " (a fit file, not a track)"), and /version/majorVersion equals `supported_major`.
void CheckFormatAndMajorVersion(const h5::File& file, const std::string& format, const std::string& description,
                                int supported_major, const std::map<std::string, std::string>& other_formats = {});

// The schema keys of our own formats that CheckHdf5AgainstSchema does not know, on every listed dataset
// present: "hex_length" (a string of exactly that many lowercase hex digits), "unit_norm" (Euclidean norm
// within that tolerance of 1), "min_exclusive" (every value above it), "codes" (integer codes 0..n-1 with
// the names listed, for messages).
void CheckExtraSchemaRules(const h5::File& file, const nlohmann::json& nodes);

class AtomicFile;

// The last step of every HDF5 writer: the written temporary file must pass the reader's `check` (one
// description of valid content: the schema) before it is renamed into place; a FormatError of the check
// names the target path instead, and leaves no file.
void CommitCheckedHdf5(AtomicFile& out, const std::function<void(const h5::File&)>& check);

// Evaluates one extent expression ("3*N", "K", "68", "*") against bound symbols; binds new symbols.
// Returns false when the extent does not match.
bool MatchExtent(const nlohmann::json& expected, std::int64_t found, SchemaDims* dims);

}  // namespace mm
