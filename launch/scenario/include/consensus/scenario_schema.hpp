#pragma once
// The scenario schema as one table: the loader accepts exactly these keys (anything else is an
// "unknown key" error) and docs/scenario.md is generated from it (`consensus-sim --schema`).
#include <string>
#include <vector>

namespace consensus {

struct SchemaField {
  const char* section;  ///< YAML path of the mapping that holds the key
  const char* key;
  const char* type;
  const char* default_value;  ///< "required" when it must be given
  const char* description;
};

const std::vector<SchemaField>& scenario_schema();
/// The table as Markdown, one section per mapping.
std::string scenario_schema_markdown();

}  // namespace consensus
