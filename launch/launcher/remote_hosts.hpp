#pragma once
// One command, many machines: consensus-launch on the clock's host starts every other host's
// part over the system's OpenSSH client, watches all of them as one run and gathers their files
// into one run folder (docs/architecture.md, "Several machines").
//
// Between the launcher and a part (over ssh's standard input and output, never a command line
// or a file others can read):
//   launcher -> part: "consensus-scenario <bytes>\n" and the scenario's text; then lines "stop"
//                     (end the run now), "send" (write the run folder as a tar stream on
//                     stdout, then remove it), "alive" each second and, in real time,
//                     "clock-probe ID" (answered at once with "clock-probe ID T2 T3 W2 W3",
//                     the host's clocks at its arrival and departure, until the done marker). End
//                     of input: the launcher or its connection is gone, so the part ends everything
//                     it started and removes its folder.
//   part -> launcher: its output lines; at the end "consensus-part-done <exit code>".
#include <string>

#include "consensus/scenario/scenario.hpp"
#include "launcher.hpp"

namespace consensus::launcher {

/// "consensus 0.1.0 (build-id 3f2a...)": this program's version and its ELF build id, what
/// --version prints and what the pre-flight compares across hosts.
std::string build_identity();

/// True if a launch of `scenario` without --host starts other hosts' parts over ssh.
bool starts_hosts_over_ssh(const scenario::Scenario& scenario);

/// The whole run from the clock's host: pre-flight of every host, start, watch, gather.
int run_over_ssh(const LaunchOptions& options, const scenario::Scenario& scenario);

/// --remote: one host's part (options.host), the scenario read from stdin.
int run_remote_part(LaunchOptions options);

/// --remote-preflight: reads the scenario from stdin and reports this host's identity, the
/// scenario's hash and the free space of the folder a part would write to.
int run_remote_preflight();

}  // namespace consensus::launcher
