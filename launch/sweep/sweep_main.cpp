// consensus-sweep SWEEP.yaml --out DIR: many runs of the reference simulator, one table.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <csignal>
#include <filesystem>
#include <iostream>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/run/run_output.hpp"
#include "consensus/sweep/runner.hpp"
#include "consensus/sweep/slurm.hpp"
#include "consensus/sweep/subprocess.hpp"
#include "consensus/sweep/sweep_file.hpp"
#include "consensus/sweep/table.hpp"

namespace {

namespace exit_code = consensus::exit_code;

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) { g_stop.store(true); }

/// The folder this program lives in (make-scenario and ../share/consensus/scenarios sit there).
std::filesystem::path program_dir() {
  std::error_code ec;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path() : self.parent_path();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Runs every point of a sweep file with the reference simulator and writes one "
      "table (docs/sweeps.md)."};
  std::string sweep_path, out;
  bool resume = false, quiet = false, schema = false;
  int jobs = 0;
  std::int64_t max_steps = consensus::scenario::kDefaultMaxSteps;
  std::string points_range;
  bool slurm = false;
  consensus::sweep::SlurmOptions slurm_options;
  app.add_option("sweep", sweep_path, "Sweep YAML file");
  app.add_option("--out,-o", out, "Sweep folder to write");
  app.add_option("--jobs,-j", jobs, "Points at once (default: one per core)");
  app.add_flag("--resume", resume, "Finish the sweep in an existing --out folder");
  app.add_flag("--quiet,-q", quiet, "No progress bar");
  app.add_flag("--schema", schema, "Print the sweep file schema as Markdown and exit");
  app.add_option("--max-steps", max_steps, "Most steps a run may have (horizon / step)")
      ->default_val(max_steps);
  app.add_flag("--slurm", slurm, "Run the points as a Slurm job array and follow it");
  app.add_option("--partition", slurm_options.partition,
                 "Slurm partition (default: the cluster's)");
  app.add_option("--chunk", slurm_options.chunk, "Slurm: points per array task")
      ->default_val(slurm_options.chunk)
      ->check(CLI::PositiveNumber);
  app.add_option("--cpus-per-task", slurm_options.cpus_per_task,
                 "Slurm: cores of each task (its -j)")
      ->default_val(slurm_options.cpus_per_task)
      ->check(CLI::PositiveNumber);
  app.add_option("--points", points_range,
                 "Only points FIRST:LAST (LAST excluded) and no table: one Slurm task's chunk")
      ->group("");
  CONSENSUS_CLI_PARSE(app, argc, argv);

  if (schema) {
    std::cout << consensus::sweep::sweep_schema_markdown();
    return exit_code::kSuccess;
  }
  if (sweep_path.empty() || out.empty()) {
    std::cerr << "consensus-sweep: a SWEEP file and --out DIR are required (see --help)\n";
    return exit_code::kBadInput;
  }
  out = consensus::run::strip_trailing_slashes(out);
  consensus::sweep::LoadOptions load;
  const auto here = program_dir();
  if (std::filesystem::exists(here / "make-scenario"))
    load.make_scenario = (here / "make-scenario").string();
  load.scenario_dirs = {(here / "../share/consensus/scenarios").string(),
                        CONSENSUS_SOURCE_SCENARIOS};
  load.max_steps = max_steps;

  consensus::sweep::SweepPlan plan;
  try {
    plan = consensus::sweep::load_sweep_file(sweep_path, load);
  } catch (const consensus::scenario::ScenarioError& e) {
    std::cerr << "consensus-sweep: " << e.what() << "\n";
    return exit_code::kBadInput;
  } catch (const std::exception& e) {  // e.g. a YAML value of an unexpected shape
    std::cerr << "consensus-sweep: " << sweep_path << ": " << e.what() << "\n";
    return exit_code::kBadInput;
  }
  consensus::sweep::RunOptions options;
  options.out = out;
  options.jobs = jobs;
  options.resume = resume;
  options.show_progress = !quiet && ::isatty(STDERR_FILENO);
  options.command_line = consensus::run::join_command_line(argc, argv);
  const bool chunk = !points_range.empty();
  if (chunk) {
    const auto colon = points_range.find(':');
    try {
      options.first = std::stoll(points_range.substr(0, colon));
      options.last = colon == std::string::npos ? options.first + 1
                                                : std::stoll(points_range.substr(colon + 1));
    } catch (const std::exception&) {
      std::cerr << "consensus-sweep: --points expects FIRST:LAST, got '" << points_range << "'\n";
      return exit_code::kBadInput;
    }
  }
  if (slurm && consensus::sweep::run_program({"sbatch", "--version"}).status != 0) {
    std::cerr << "consensus-sweep: --slurm needs Slurm's sbatch, squeue and sacct on PATH "
                 "(Debian's slurm-client)\n";
    return exit_code::kBadInput;
  }
  try {
    // Slurm tasks share one folder the submitter prepared: each checks it holds this plan.
    consensus::sweep::prepare_sweep_folder(plan, out, resume || chunk);
  } catch (const std::exception& e) {
    std::cerr << "consensus-sweep: " << e.what() << "\n";
    return exit_code::kBadInput;
  }

  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  if (!quiet)
    std::cerr << "consensus-sweep: " << plan.points.size() << " points of '" << plan.name
              << "' into " << out << "\n";
  consensus::sweep::SweepOutcome outcome;
  if (slurm) {
    // The tasks run on other machines: every path they get is absolute (a shared file system).
    slurm_options.program = (here / "consensus-sweep").string();
    slurm_options.sweep_file = std::filesystem::absolute(sweep_path).string();
    slurm_options.out = std::filesystem::absolute(out).string();
    slurm_options.show_progress = options.show_progress;
    try {
      outcome = consensus::sweep::run_on_slurm(plan, slurm_options, g_stop);
    } catch (const std::exception& e) {
      std::cerr << "consensus-sweep: " << e.what() << "\n";
      return exit_code::kFailure;
    }
  } else {
    outcome = consensus::sweep::run_points(plan, options, g_stop);
  }
  if (chunk) {
    if (!outcome.error.empty()) std::cerr << "consensus-sweep: " << outcome.error << "\n";
    return !outcome.error.empty() ? exit_code::kFailure
           : outcome.interrupted  ? exit_code::kInterrupted
                                  : exit_code::kSuccess;
  }
  try {
    const auto counts = consensus::sweep::write_tables(plan, out);
    if (!outcome.error.empty()) std::cerr << "consensus-sweep: stopped: " << outcome.error << "\n";
    if (outcome.interrupted)
      std::cerr << "consensus-sweep: interrupted; " << counts.rows << " of " << plan.points.size()
                << " points finished and kept (--resume runs the rest)\n";
    std::cout << "sweep '" << plan.name << "': " << counts.rows << "/" << plan.points.size()
              << " points (" << outcome.skipped << " from before), " << counts.converged
              << " converged, " << counts.failed << " not completed; " << outcome.wall_s
              << " s\ntable: " << out << "/sweep.csv\n";
    if (!outcome.error.empty()) return exit_code::kFailure;
    return outcome.interrupted ? exit_code::kInterrupted : exit_code::kSuccess;
  } catch (const std::exception& e) {
    std::cerr << "consensus-sweep: " << e.what() << "\n";
    return exit_code::kFailure;
  }
}
