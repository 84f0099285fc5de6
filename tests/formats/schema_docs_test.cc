// The human-readable schema documents (schemas/*.md) and the machine-readable descriptions the validators
// use (schemas/*.schema.json) cannot drift apart: every item the JSON names must appear in the document,
// and the document must state the same format name and version.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "formats/schema.h"

namespace mm {
namespace {

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void CollectNames(const nlohmann::json& j, std::set<std::string>* names) {
  if (j.is_object()) {
    for (const auto& [key, value] : j.items()) {
      if ((key == "path" || key == "name") && value.is_string()) names->insert(value.get<std::string>());
      CollectNames(value, names);
    }
  } else if (j.is_array()) {
    for (const auto& v : j) CollectNames(v, names);
  }
}

TEST(SchemaDocs, EveryEmbeddedSchemaIsTheFileInSchemasDir) {
  const std::filesystem::path dir = std::filesystem::path(MM_SOURCE_ROOT) / "schemas";
  for (const std::string& name : EmbeddedSchemaNames()) {
    const auto on_disk = nlohmann::json::parse(ReadText(dir / (name + ".schema.json")));
    EXPECT_EQ(on_disk, EmbeddedSchema(name)) << name << ": rebuild to re-embed the schema";
  }
}

TEST(SchemaDocs, EveryItemOfEverySchemaIsDocumented) {
  const std::filesystem::path dir = std::filesystem::path(MM_SOURCE_ROOT) / "schemas";
  for (const std::string& name : EmbeddedSchemaNames()) {
    const std::filesystem::path doc = dir / (name + ".md");
    ASSERT_TRUE(std::filesystem::exists(doc)) << "schema " << name << " has no document " << doc;
    const std::string text = ReadText(doc);
    const nlohmann::json& schema = EmbeddedSchema(name);
    EXPECT_NE(text.find(schema.at("format").get<std::string>()), std::string::npos)
        << doc << " does not name the format " << schema.at("format");
    const std::string version = std::to_string(schema.at("version").at("major").get<int>()) + "." +
                                std::to_string(schema.at("version").at("minor").get<int>());
    EXPECT_NE(text.find(version), std::string::npos) << doc << " does not state version " << version;
    std::set<std::string> names;
    CollectNames(schema, &names);
    EXPECT_FALSE(names.empty()) << name;
    for (const std::string& item : names) {
      EXPECT_NE(text.find(item), std::string::npos) << doc << " does not document `" << item << "`";
    }
  }
}

TEST(SchemaDocs, EveryDocumentHasASchema) {
  const std::filesystem::path dir = std::filesystem::path(MM_SOURCE_ROOT) / "schemas";
  const std::vector<std::string> names = EmbeddedSchemaNames();
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".md" || entry.path().filename() == "README.md") continue;
    const std::string stem = entry.path().stem().string();
    EXPECT_NE(std::find(names.begin(), names.end(), stem), names.end()) << entry.path() << " has no schema";
  }
}

}  // namespace
}  // namespace mm
