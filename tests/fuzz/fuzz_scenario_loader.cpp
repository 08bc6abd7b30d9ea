// libFuzzer target (tests/fuzz): the scenario loader on arbitrary text. A bad file must end in
// ScenarioError (file, line, field); a crash, a sanitizer report, a hang or any other
// exception is a finding.
#include <cstdint>
#include <string>

#include "consensus/scenario/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > (1u << 16)) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    // A small step limit: a huge horizon is refused by the loader, never allocated.
    (void)consensus::scenario::load_scenario_string(text, "<fuzz>", 100000);
  } catch (const consensus::scenario::ScenarioError&) {
  }
  return 0;
}
