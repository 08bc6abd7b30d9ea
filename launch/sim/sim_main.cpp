// consensus-sim SCENARIO [--out DIR]: the in-process reference simulator.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <filesystem>
#include <functional>
#include <iostream>
#include <optional>

#include "consensus/error/error.hpp"
#include "consensus/exit_code/exit_code.hpp"
#include "consensus/recording/recorder_thread.hpp"
#include "consensus/recording/run_recorder.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/scenario/preflight.hpp"
#include "consensus/scenario/scenario.hpp"
#include "consensus/scenario/scenario_schema.hpp"
#include "consensus/sim/simulator.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Runs every robot of a scenario in one process (the reference simulator)."};
  std::string scenario_path, out;
  bool overwrite = false, quiet = false, schema = false, ignore_check = false;
  app.add_option("scenario", scenario_path, "Scenario YAML file");
  app.add_option("--out,-o", out, "Run folder to write (default: runs/<scenario name>)");
  app.add_flag("--overwrite", overwrite, "Replace an existing run folder");
  app.add_flag("--quiet,-q", quiet, "Print only the one-line summary");
  app.add_flag("--schema", schema, "Print the scenario schema as Markdown and exit");
  app.add_flag("--ignore-check", ignore_check, "Run even if the pre-flight check finds errors");
  std::int64_t max_steps = consensus::scenario::kDefaultMaxSteps;
  app.add_option("--max-steps", max_steps, "Most steps a run may have (horizon / step)")
      ->default_val(max_steps);
  CONSENSUS_CLI_PARSE(app, argc, argv);

  if (schema) {
    std::cout << consensus::scenario::scenario_schema_markdown();
    return consensus::exit_code::kSuccess;
  }
  if (scenario_path.empty()) {
    std::cerr << "consensus-sim: a SCENARIO file is required (see --help)\n";
    return consensus::exit_code::kBadInput;
  }
  const std::string command_line = consensus::run::join_command_line(argc, argv);
  namespace exit_code = consensus::exit_code;
  try {
    const consensus::scenario::Scenario scenario =
        consensus::scenario::load_scenario_file(scenario_path, max_steps);
    // The pre-flight check of consensus-check; on errors nothing is written.
    if (!consensus::scenario::preflight_gate(scenario, ignore_check, "consensus-sim"))
      return consensus::scenario::kPreflightRefused;
    if (out.empty()) out = "runs/" + scenario.name;
    consensus::run::check_run_target(out, overwrite);  // also makes its parent folders
    consensus::run::require_room_for_run(scenario, out);
    consensus::run::RunFolder folder(out, overwrite);
    for (const std::string& stale : folder.stale_partials())
      std::cerr << "consensus-sim: found " << stale << "\n";
    const bool show_progress = !quiet && ::isatty(STDERR_FILENO);  // no \r litter in logs
    auto progress = [&](std::int64_t k) {
      if (show_progress)
        std::cerr << "\r  t = " << double(k) * scenario.step << " / " << scenario.horizon() << " s"
                  << std::flush;
    };
    // run.mcap is written as the run goes (docs/recording.md), so a run that dies keeps its
    // complete chunks.
    std::optional<consensus::recording::RunRecorder> recording;
    if (scenario.output.mcap) {
      consensus::recording::RunInfo info;
      info.writer = "consensus-sim";
      info.command_line = command_line;
      char host[256] = "";
      ::gethostname(host, sizeof host - 1);
      info.hosts = {host};
      // With a network model each receiver's rows carry what its edges did; without one the
      // recorder writes each edge's constant delay at its sender's rows.
      info.constant_edge_delays = !scenario.has_network_model();
      recording.emplace(scenario, info,
                        (std::filesystem::path(folder.staging()) / "run.mcap").string());
      recording->log(0.0, consensus::recording::LogLevel::Info,
                     "start: " + std::to_string(scenario.robots.size()) +
                         " robots in one process (consensus-sim)");
    }
    // The simulating thread only copies each row's text; the recorder's thread makes the
    // messages (docs/recording.md, "Cost").
    std::optional<consensus::recording::RecorderThread> recorder;
    if (recording) recorder.emplace(*recording);
    std::function<void(int, std::string_view)> on_row;
    if (recorder) on_row = [&](int id, std::string_view row) { recorder->robot_row(id, row); };
    consensus::sim::EdgeRowCallback on_edges;
    if (recorder && scenario.has_network_model())
      on_edges = [&](const consensus::method::RobotSetup& robot, std::int64_t step,
                     const std::vector<std::int64_t>& used, const std::vector<bool>& lost) {
        for (std::size_t j = 0; j < used.size(); ++j)
          recorder->edge_step(recording->edge_index(robot.in_edges[j].from, robot.id), step,
                              step - used[j], lost[j]);
      };
    const auto outcome =
        consensus::sim::simulate(scenario, folder.staging(), progress, 2000, on_row, on_edges);
    if (show_progress) std::cerr << "\r";
    // The last events and the summary section are written while this thread summarizes the run.
    if (recorder)
      recorder->then([failure = outcome.failure](consensus::recording::RunRecorder& r) {
        using consensus::recording::LogLevel;
        const double t = r.time_reached();
        if (!failure.empty()) r.log(t, LogLevel::Error, "fault: " + failure);
        r.log(t, failure.empty() ? LogLevel::Info : LogLevel::Error,
              failure.empty() ? "stop: horizon reached" : "stop: run failed");
        r.finish();
      });
    consensus::run::write_run_metadata(folder.staging(), scenario, command_line);
    const auto summary = consensus::run::summarize_run(folder.staging(), scenario, outcome.failure);
    if (recorder) {
      recorder->drain();  // run.mcap is whole before the run folder is
      recorder.reset();
    }
    folder.commit();
    std::cout << summary.one_line(scenario) << "\n";
    if (!quiet) std::cout << "run folder: " << folder.target() << "\n";
    return outcome.failure.empty() ? exit_code::kSuccess : exit_code::kFailure;
  } catch (const std::exception& e) {  // a bad scenario or --out: kBadInput (error::Kind)
    std::cerr << "consensus-sim: " << e.what() << "\n";
    return consensus::error::exit_status_of(e);
  }
}
