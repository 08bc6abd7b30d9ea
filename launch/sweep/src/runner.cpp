#include "consensus/sweep/runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <system_error>
#include <thread>
#include <vector>

#include "consensus/run/run_output.hpp"
#include "consensus/scenario/preflight.hpp"
#include "consensus/sim/simulator.hpp"

using consensus::run::require_room_for_run;
using consensus::run::RunFolder;
using consensus::run::summarize_run;
using consensus::run::write_failed_run_summary;
using consensus::run::write_run_metadata;
using consensus::run::write_text_file;
using consensus::scenario::Finding;
using consensus::scenario::load_scenario_string;
using consensus::scenario::PreflightReport;
using consensus::scenario::Scenario;
using consensus::scenario::ScenarioError;
using consensus::scenario::Severity;
using consensus::sim::simulate;
using consensus::sim::SimulationOutcome;

namespace fs = std::filesystem;

namespace consensus::sweep {

namespace {

/// FNV-1a 64-bit of a point's scenario text: plan.json records it so --resume can tell that
/// the sweep file still describes the same points.
std::string text_hash(const std::string& text) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buffer[17];
  std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(h));
  return buffer;
}

std::string plan_json(const SweepPlan& plan) {
  nlohmann::json j;
  j["sweep"] = plan.name;
  j["mode"] = plan.mode;
  // Names only: the same sweep reached by another path (a Slurm task's absolute one) is the
  // same plan; the point hashes cover the content.
  j["base"] = fs::path(plan.base).filename().string();
  nlohmann::json axes = nlohmann::json::array();
  for (const Axis& a : plan.axes)
    axes.push_back({{"key", a.key}, {"draw", draw_name(a.draw)}, {"values", a.values}});
  j["axes"] = axes;
  j["metrics"] = plan.metrics;
  nlohmann::json points = nlohmann::json::array();
  for (const Point& p : plan.points) points.push_back(text_hash(p.scenario_text));
  j["point_scenario_hashes"] = points;
  return j.dump(1) + "\n";
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// Written into a RunFolder's staging folder and renamed with it, so its presence means done.
void write_atomically(const fs::path& path, const std::string& text) {
  const fs::path staging = path.string() + ".partial";
  write_text_file(staging.string(), text);
  fs::rename(staging, path);
}

/// Thrown from the simulator's progress callback when the sweep is told to stop.
struct PointAbandoned {};

struct PointResult {
  std::string status;  ///< completed | failed | refused | invalid
  std::string failure;
};

/// One point, start to end: load, pre-flight, simulate, summarise, point.json, commit.
PointResult run_point(const SweepPlan& plan, const Point& point, const std::string& target,
                      const std::string& command_line, const std::atomic<bool>& stop,
                      std::vector<std::string>& stale) {
  const auto start = std::chrono::steady_clock::now();
  RunFolder folder(target, false);
  for (const std::string& s : folder.stale_partials()) stale.push_back(s);
  const std::string scenario_file = target + "/scenario.yaml";
  PointResult result;
  std::optional<Scenario> scenario;
  try {
    scenario = load_scenario_string(point.scenario_text, scenario_file, plan.max_steps);
  } catch (const ScenarioError& e) {
    // Only random draws get here (listed values were checked when the sweep file loaded).
    result = {"invalid", std::string("the scenario does not load: ") + e.what()};
  }
  if (scenario) {
    const PreflightReport report = preflight(*scenario);
    if (!report.ok() && !plan.ignore_check) {
      std::string why;
      for (const Finding& f : report.findings)
        if (f.severity == Severity::Error)
          why += (why.empty() ? "" : "; ") + f.message + " [" + f.code + "]";
      result = {"refused", "refused by the pre-flight check: " + why};
    }
  }
  if (scenario && result.status.empty()) {
    require_room_for_run(*scenario, target);
    auto progress = [&](std::int64_t) {
      if (stop.load(std::memory_order_relaxed)) throw PointAbandoned{};
    };
    SimulationOutcome outcome;
    bool summarised = false;
    try {
      outcome = simulate(*scenario, folder.staging(), progress, 500);
    } catch (const std::exception& e) {
      // The method's own refusals mid-run (std::domain_error "observer: estimated inertia is
      // not positive definite") are the point's result; a file that cannot be written (a
      // std::system_error "cannot write PATH: ...", run_output.hpp) or another system error is
      // the sweep's fault.
      if (dynamic_cast<const std::system_error*>(&e)) throw;
      outcome.failure = e.what();
      write_failed_run_summary(folder.staging(), *scenario, outcome.failure);
      summarised = true;
    }
    write_run_metadata(folder.staging(), *scenario, command_line);
    if (!summarised) {
      try {
        summarize_run(folder.staging(), *scenario, outcome.failure);
      } catch (const std::runtime_error& e) {  // nothing written to summarise: the run's cause
        write_failed_run_summary(folder.staging(), *scenario,
                                 outcome.failure.empty() ? e.what() : outcome.failure);
      }
    }
    result = outcome.failure.empty() ? PointResult{"completed", ""}
                                     : PointResult{"failed", outcome.failure};
  } else {
    write_text_file(folder.staging() + "/scenario.yaml", point.scenario_text);
    if (scenario) {
      write_run_metadata(folder.staging(), *scenario, command_line);
      write_failed_run_summary(folder.staging(), *scenario, result.failure);
    }
  }
  nlohmann::json j;
  j["index"] = point.index;
  nlohmann::json values = nlohmann::json::object();
  for (std::size_t a = 0; a < plan.axes.size(); ++a)
    values[plan.axes[a].key] = plan.value(point, a);
  j["values"] = values;
  j["status"] = result.status;
  j["failure"] = result.failure;
  j["wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  write_text_file(folder.staging() + "/point.json", j.dump(1) + "\n");
  folder.commit();
  return result;
}

std::string format_duration(double seconds) {
  char buffer[32];
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  if (seconds < 100)
    std::snprintf(buffer, sizeof buffer, "%.0f s", seconds);
  else if (seconds < 6000)
    std::snprintf(buffer, sizeof buffer, "%.0f min", seconds / 60);
  else
    std::snprintf(buffer, sizeof buffer, "%.1f h", seconds / 3600);
  return buffer;
}

}  // namespace

std::string point_folder(const std::string& out, std::int64_t index) {
  return (fs::path(out) / "points" / std::to_string(index)).string();
}

void prepare_sweep_folder(const SweepPlan& plan, const std::string& out, bool resume) {
  const fs::path dir(out);
  const std::string wanted = plan_json(plan);
  if (fs::exists(dir)) {
    if (!resume)
      throw std::runtime_error(out +
                               " already exists: --resume finishes the sweep in it, or choose "
                               "another --out");
    const fs::path recorded = dir / "plan.json";
    if (!fs::exists(recorded))
      throw std::runtime_error(out + " is not a sweep folder (no plan.json)");
    if (read_file(recorded) != wanted)
      throw std::runtime_error(
          out + "/plan.json describes other points than " + plan.file +
          " now does (the sweep file, its base scenario or the program changed): --resume "
          "would mix two sweeps in one table; use another --out");
    fs::create_directories(dir / "points");
    return;
  }
  fs::create_directories(dir / "points");
  write_atomically(dir / "sweep.yaml", plan.text);
  write_atomically(dir / "plan.json", wanted);
}

SweepOutcome run_points(const SweepPlan& plan, const RunOptions& options,
                        const std::atomic<bool>& stop) {
  const auto start = std::chrono::steady_clock::now();
  SweepOutcome outcome;
  const auto total = std::int64_t(plan.points.size());
  const std::int64_t first = std::max<std::int64_t>(0, options.first);
  const std::int64_t last = options.last < 0 ? total : std::min(options.last, total);
  std::vector<std::int64_t> todo;
  for (std::int64_t i = first; i < last; ++i) {
    ++outcome.planned;
    const fs::path done = fs::path(point_folder(options.out, i)) / "point.json";
    if (fs::exists(done)) {
      ++outcome.skipped;
      std::ifstream in(done);
      const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
      if (!j.is_object() || j.value("status", "") != "completed") ++outcome.failed;
      continue;
    }
    todo.push_back(i);
  }
  int jobs =
      options.jobs > 0 ? options.jobs : int(std::max(1u, std::thread::hardware_concurrency()));
  jobs = int(std::min<std::int64_t>(jobs, std::max<std::size_t>(1, todo.size())));

  std::atomic<std::size_t> next{0};
  std::atomic<std::int64_t> ran{0}, failed{0};
  std::mutex mutex;  // guards error and stale
  std::string error;
  std::vector<std::string> stale;
  std::atomic<bool> fault{false};
  auto worker = [&] {
    std::vector<std::string> my_stale;
    while (!stop.load() && !fault.load()) {
      const std::size_t k = next.fetch_add(1);
      if (k >= todo.size()) break;
      const Point& point = plan.points[std::size_t(todo[k])];
      try {
        const PointResult r = run_point(
            plan, point, point_folder(options.out, point.index),
            options.command_line + " (point " + std::to_string(point.index) + ")", stop, my_stale);
        ++ran;
        if (r.status != "completed") ++failed;
      } catch (const PointAbandoned&) {
        break;
      } catch (const std::exception& e) {
        // Not a property of the point (disk full, unwritable folder): stop the sweep.
        std::lock_guard<std::mutex> lock(mutex);
        if (error.empty()) error = "point " + std::to_string(point.index) + ": " + e.what();
        fault = true;
      }
    }
    std::lock_guard<std::mutex> lock(mutex);
    for (std::string& s : my_stale) stale.push_back(std::move(s));
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < jobs; ++t) threads.emplace_back(worker);

  // Live progress: points done / failed, rate and ETA, redrawn in place.
  auto draw = [&](bool final_line) {
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const std::int64_t done = outcome.skipped + ran.load();
    const double rate = elapsed > 0 ? double(ran.load()) / elapsed : 0.0;
    const double eta = rate > 0 ? double(outcome.planned - done) / rate : NAN;
    const int width = 30;
    const int filled = outcome.planned ? int(width * done / outcome.planned) : width;
    char line[256];
    std::snprintf(line, sizeof line,
                  "\r[%s%s] %lld/%lld points, %lld failed, %.1f points/s, %s %s   ",
                  std::string(std::size_t(filled), '#').c_str(),
                  std::string(std::size_t(width - filled), '.').c_str(),
                  static_cast<long long>(done), static_cast<long long>(outcome.planned),
                  static_cast<long long>(outcome.failed + failed.load()), rate,
                  final_line ? "in" : "ETA", format_duration(final_line ? elapsed : eta).c_str());
    std::cerr << line << (final_line ? "\n" : "") << std::flush;
  };
  if (options.show_progress) {
    bool running = true;
    while (running) {
      running = false;
      for (int i = 0;
           i < 5 && ran.load() + outcome.skipped < outcome.planned && !stop.load() && !fault.load();
           ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      running = ran.load() + outcome.skipped < outcome.planned && !stop.load() && !fault.load();
      draw(false);
    }
  }
  for (std::thread& t : threads) t.join();
  if (options.show_progress) draw(true);

  outcome.ran = ran.load();
  outcome.failed += failed.load();
  outcome.interrupted = outcome.skipped + outcome.ran < outcome.planned && error.empty();
  outcome.error = error;
  // Every RunFolder lists the same dead staging folders: say each once.
  std::sort(stale.begin(), stale.end());
  stale.erase(std::unique(stale.begin(), stale.end()), stale.end());
  for (const std::string& s : stale) std::cerr << "consensus-sweep: found " << s << "\n";
  outcome.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return outcome;
}

}  // namespace consensus::sweep
