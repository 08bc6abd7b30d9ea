#pragma once
// The scenario schema as one table: the loader accepts exactly these keys (anything else is an
// "unknown key" error) and docs/scenario.md is generated from it (`consensus-sim --schema`).
// Defaults have one home, the initialisers of the structs the loader fills (ControllerGains,
// RetractionSettings, EdgeSpec, OutputSpec, Scenario): the table prints them from
// default-constructed structs, and the loader falls back to the same members.
#include <string>
#include <vector>

namespace consensus::scenario {

struct SchemaField {
  std::string section;  ///< YAML path of the mapping that holds the key
  std::string key;
  std::string type;
  std::string default_value;  ///< "required" when it must be given; else read off the structs
  std::string description;
};

const std::vector<SchemaField>& scenario_schema();
/// A schema table (the scenario's, the sweep file's) as Markdown, one section per mapping.
std::string schema_markdown(const std::vector<SchemaField>& table);
/// scenario_schema() as Markdown.
std::string scenario_schema_markdown();

}  // namespace consensus::scenario
