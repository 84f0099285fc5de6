// Machine-readable format descriptions (schemas/*.schema.json, embedded into the library at build time)
// and the generic HDF5 checker that walks them. The schema documents in schemas/*.md describe the same
// items; tests/formats/schema_docs_test.cc keeps the two from drifting apart.
#pragma once

#include <cstdint>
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

// Evaluates one extent expression ("3*N", "K", "68", "*") against bound symbols; binds new symbols.
// Returns false when the extent does not match.
bool MatchExtent(const nlohmann::json& expected, std::int64_t found, SchemaDims* dims);

}  // namespace mm
