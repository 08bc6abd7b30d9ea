#pragma once
// The exit statuses of every program of the project (consensus-sim, consensus-check,
// consensus-launch, consensus-agent, consensus-clock, consensus-robot, consensus-security):
// one table, so that a script tells the same cause by the same number from any of them
// (docs/architecture.md, "Exit statuses").

namespace consensus::exit_code {

/// The run (or the check) did what was asked; warnings may have been printed.
inline constexpr int kSuccess = 0;
/// The run failed while it ran: numerics, DDS, a timeout, a refused peer, a link fault, a run
/// folder that could not be written or moved into place. summary.json says why.
inline constexpr int kFailure = 1;
/// Nothing ran: a bad command line, a scenario file that does not load, a --out that is
/// refused (a control character, a folder that cannot be made, a target --overwrite may not
/// replace).
inline constexpr int kBadInput = 2;
/// This process stopped because another one failed or went silent: an agent whose run the
/// clock stopped, a consensus-robot whose agent went silent (its watchdog stopped the arm).
inline constexpr int kStoppedByOther = 3;
/// The scenario loads, but the pre-flight check (consensus-check) finds errors: the report of
/// consensus-check, and the refusal of consensus-sim and consensus-launch without
/// --ignore-check. Nothing ran.
inline constexpr int kPreflightFailed = 4;
/// SIGINT or SIGTERM (128 + SIGINT, as shells report an interrupted command).
inline constexpr int kInterrupted = 130;

/// A CLI11 parse error's status on this table: --help and --version stay kSuccess, everything
/// else (CLI11's own 100+ codes) is kBadInput. Use with CLI::App::exit:
///   try { app.parse(argc, argv); } catch (const CLI::ParseError& e) {
///     return exit_code::of_parse_error(app.exit(e)); }
inline int of_parse_error(int cli11_status) { return cli11_status == 0 ? kSuccess : kBadInput; }

}  // namespace consensus::exit_code

/// CLI11_PARSE with the statuses of this table (needs <CLI/CLI.hpp> where it is used).
#define CONSENSUS_CLI_PARSE(app, argc, argv)                              \
  try {                                                                   \
    (app).parse((argc), (argv));                                          \
  } catch (const CLI::ParseError& parse_error) {                          \
    return consensus::exit_code::of_parse_error((app).exit(parse_error)); \
  }
