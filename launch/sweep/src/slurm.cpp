#include "consensus/sweep/slurm.hpp"

#include <sys/stat.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include "consensus/run/run_output.hpp"
#include "consensus/sweep/subprocess.hpp"

using consensus::run::write_text_file;

namespace fs = std::filesystem;

namespace consensus::sweep {

namespace {

/// 'text' for sh, with embedded quotes closed and reopened.
std::string sh_quote(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

std::string trimmed(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  return text;
}

bool finished(const std::string& out, std::int64_t index) {
  return fs::exists(fs::path(point_folder(out, index)) / "point.json");
}

/// "0-3,5,9-11" from ascending task ids.
std::string array_spec(const std::vector<std::int64_t>& tasks) {
  std::string spec;
  for (std::size_t i = 0; i < tasks.size();) {
    std::size_t j = i;
    while (j + 1 < tasks.size() && tasks[j + 1] == tasks[j] + 1) ++j;
    spec += (spec.empty() ? "" : ",") + std::to_string(tasks[i]) +
            (j > i ? "-" + std::to_string(tasks[j]) : "");
    i = j + 1;
  }
  return spec;
}

}  // namespace

SweepOutcome run_on_slurm(const SweepPlan& plan, const SlurmOptions& options,
                          const std::atomic<bool>& stop) {
  const auto start = std::chrono::steady_clock::now();
  SweepOutcome outcome;
  const auto total = std::int64_t(plan.points.size());
  const std::int64_t chunk = std::max<std::int64_t>(1, options.chunk);
  std::vector<std::int64_t> tasks;
  for (std::int64_t task = 0; task * chunk < total; ++task) {
    bool needed = false;
    for (std::int64_t i = task * chunk; i < std::min(total, (task + 1) * chunk); ++i)
      needed |= !finished(options.out, i);
    if (needed) tasks.push_back(task);
  }
  outcome.planned = total;
  for (std::int64_t i = 0; i < total; ++i) outcome.skipped += finished(options.out, i);
  if (tasks.empty()) return outcome;

  // The array script: task a runs points [a chunk, (a + 1) chunk) into the shared folder.
  const fs::path dir = fs::path(options.out) / "slurm";
  fs::create_directories(dir);
  const fs::path script = dir / "array.sh";
  std::ostringstream sh;
  sh << "#!/bin/sh\n"
     << "# consensus-sweep: one Slurm array task runs " << chunk << " points of " << plan.name
     << " (docs/sweeps.md)\n"
     << "first=$((SLURM_ARRAY_TASK_ID * " << chunk << "))\n"
     << "exec " << sh_quote(options.program) << " " << sh_quote(options.sweep_file) << " --out "
     << sh_quote(options.out) << " --points \"$first:$((first + " << chunk << "))\" -j "
     << "\"${SLURM_CPUS_PER_TASK:-" << options.cpus_per_task << "}\" --quiet --max-steps "
     << plan.max_steps << "\n";
  write_text_file(script.string(), sh.str());
  ::chmod(script.c_str(), 0755);

  std::vector<std::string> sbatch = {"sbatch",
                                     "--parsable",
                                     "--job-name=consensus-sweep-" + plan.name,
                                     "--array=" + array_spec(tasks),
                                     "--output=" + (dir / "task-%a.log").string(),
                                     "--cpus-per-task=" + std::to_string(options.cpus_per_task)};
  if (!options.partition.empty()) sbatch.push_back("--partition=" + options.partition);
  sbatch.push_back(script.string());
  const ProgramResult submitted = run_program(sbatch);
  if (submitted.status == -1)
    throw std::runtime_error(submitted.err +
                             " (Slurm's sbatch, squeue and sacct must be on PATH: "
                             "Debian's slurm-client)");
  if (submitted.status != 0)
    throw std::runtime_error("sbatch refused the job array: " +
                             trimmed(submitted.err.empty() ? submitted.out : submitted.err));
  std::string job = trimmed(submitted.out);
  job = job.substr(0, job.find(';'));  // "id;cluster" on federated clusters
  std::cerr << "consensus-sweep: submitted Slurm job " << job << ": " << tasks.size()
            << " array tasks of up to " << chunk << " points (logs in " << dir.string()
            << "/task-<n>.log)\n";

  // Follow: squeue lists the job's tasks while any is pending or running.
  bool cancelled = false;
  while (true) {
    const ProgramResult queue =
        run_program({"squeue", "--noheader", "--jobs=" + job, "--format=%T"});
    // A finished job leaves the queue; once it is purged squeue says "Invalid job id".
    const bool gone = (queue.status == 0 && trimmed(queue.out).empty()) ||
                      queue.err.find("Invalid job id") != std::string::npos;
    if (queue.status != 0 && !gone)
      std::cerr << "consensus-sweep: squeue: " << trimmed(queue.err) << " (retrying)\n";
    if (options.show_progress) {
      std::int64_t done = 0;
      for (std::int64_t i = 0; i < total; ++i) done += finished(options.out, i);
      std::istringstream states(queue.out);
      std::int64_t running = 0, pending = 0;
      for (std::string state; std::getline(states, state);) {
        running += state == "RUNNING";
        pending += state == "PENDING";
      }
      const double elapsed =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::fprintf(stderr, "\rjob %s: %lld/%lld points, %lld tasks running, %s pending, %.0f s   ",
                   job.c_str(), static_cast<long long>(done), static_cast<long long>(total),
                   static_cast<long long>(running), pending ? "some" : "none", elapsed);
    }
    if (gone) break;
    if (stop.load() && !cancelled) {
      run_program({"scancel", job});
      std::cerr << "\nconsensus-sweep: cancelled Slurm job " << job << "\n";
      cancelled = true;
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(options.poll_seconds));
  }
  if (options.show_progress) std::cerr << "\n";

  // End states, where the cluster keeps accounting; the point folders are what counts.
  const ProgramResult acct = run_program({"sacct", "--noheader", "--parsable2", "--allocations",
                                          "--jobs=" + job, "--format=JobID,State,ExitCode"});
  if (acct.status == 0) {
    std::istringstream lines(acct.out);
    for (std::string line; std::getline(lines, line);)
      if (!line.empty() && line.find("|COMPLETED|") == std::string::npos)
        std::cerr << "consensus-sweep: Slurm task " << line << "\n";
  } else {
    std::cerr << "consensus-sweep: sacct has no record of job " << job << " (" << trimmed(acct.err)
              << "); the point folders say what finished\n";
  }
  std::int64_t done = 0;
  for (std::int64_t i = 0; i < total; ++i) done += finished(options.out, i);
  outcome.ran = done - outcome.skipped;
  outcome.interrupted = cancelled && done < total;
  if (!cancelled && done < total) {
    std::vector<std::int64_t> failed_tasks;
    for (std::int64_t task : tasks)
      for (std::int64_t i = task * chunk; i < std::min(total, (task + 1) * chunk); ++i)
        if (!finished(options.out, i)) {
          failed_tasks.push_back(task);
          break;
        }
    std::string list;
    for (std::int64_t t : failed_tasks) list += (list.empty() ? "" : ", ") + std::to_string(t);
    outcome.error = std::to_string(total - done) + " points have no folder: array task(s) " + list +
                    " ended early (see " + dir.string() +
                    "/task-<n>.log); --resume [--slurm] runs them again";
  }
  outcome.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return outcome;
}

}  // namespace consensus::sweep
