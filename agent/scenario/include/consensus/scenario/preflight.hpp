#pragma once
// Pre-flight check of a scenario (consensus-check, and consensus-sim before it runs): which of
// the paper's theorems covers the graph and delays, whether the initial conditions sit in the
// sliding patch, whether the RK4 step is below the stiffness estimate of SPEC 7, and whether
// the true parameters satisfy Property 1. Errors break a theorem's assumptions (or the
// integrator); warnings only weaken the guarantee.
#include <Eigen/Core>
#include <complex>
#include <optional>
#include <string>
#include <vector>

#include "consensus/exit_code/exit_code.hpp"
#include "consensus/scenario/scenario.hpp"

namespace consensus::scenario {

enum class Severity { Info, Warning, Error };
const char* severity_name(Severity severity);

/// Stable finding codes, so tests and scripts can match a finding without parsing its message.
namespace check_code {
inline constexpr const char* kTheorem1 = "theorem-1";  ///< info: Theorem 1 applies
inline constexpr const char* kTheorem2 = "theorem-2";  ///< info: Theorem 2 applies
inline constexpr const char* kNoSpanningTree = "no-spanning-tree";
inline constexpr const char* kSingleRobot = "single-robot";  ///< warning: nothing to agree with
inline constexpr const char* kDelaysNotStronglyConnected = "delays-not-strongly-connected";
inline constexpr const char* kStepUnstable = "step-unstable";     ///< h > h_max
inline constexpr const char* kStepMargin = "step-margin";         ///< h > h_max / 2
inline constexpr const char* kHoldUnstable = "hold-unstable";     ///< sampled: hold_mode T >= 2
inline constexpr const char* kHoldMargin = "hold-margin";         ///< sampled: hold_mode T >= 1
inline constexpr const char* kExactSignStep = "exact-sign-step";  ///< exact sign, h > 1e-4
inline constexpr const char* kC1 = "c1-observer-position";        ///< xhat0 != q0
inline constexpr const char* kC2 = "c2-velocity-error";           ///< |vhat0 - v0| >= lambda1
inline constexpr const char* kParameters = "true-parameters-outside-p";
inline constexpr const char* kRealtimeContinuous = "realtime-needs-sampled";  ///< real time
inline constexpr const char* kRealtimeZeroDelay = "realtime-zero-delay";      ///< real time
// Network models (docs/networks.md).
inline constexpr const char* kNetworkDelayRange = "network-delay-range";    ///< info, per edge
inline constexpr const char* kNetworkTimeVarying = "network-time-varying";  ///< outside the paper
inline constexpr const char* kNetworkLoss = "network-loss";                 ///< lost samples
inline constexpr const char* kNetworkDeliversNothing = "network-delivers-nothing";  ///< loss = 1
inline constexpr const char* kNetworkNotStronglyConnected = "network-not-strongly-connected";
inline constexpr const char* kNetworkRealtime = "network-realtime";  ///< models are lockstep only
}  // namespace check_code

struct Finding {
  Severity severity = Severity::Info;
  std::string code;  ///< one of check_code
  std::string message;
  int robot = 0;  ///< robot id the finding is about, 0 for the whole network
};

/// Above this many robots the report leaves the Laplacian's eigenvalues out: they cost O(N^3)
/// (2 s at 1000 robots, 16 s at 2000), and no finding depends on them (the theorems need only
/// the spanning tree and strong connectivity, found by graph searches).
inline constexpr int kMaxRobotsForEigenvalues = 500;

struct GraphProperties {
  std::vector<int> roots;  ///< robot ids
  bool spanning_tree = false;
  bool strongly_connected = false;
  /// Empty above kMaxRobotsForEigenvalues robots.
  std::vector<std::complex<double>> laplacian_eigenvalues;
  std::optional<Eigen::VectorXd> gamma;  ///< gamma' L = 0, sum 1; only with a spanning tree
  double max_degree = 0.0;               ///< D
  double max_delay = 0.0;                ///< max T_ij [s]
  bool has_delays() const { return max_delay > 0.0; }
};

/// SPEC 7 stiffness estimate: the fastest mode is the larger of the observer mode
/// a lambda1 / 2 (smooth sign only) and the controller-through-inertia mode max K / lambda_min,
/// maximised over the robots.
struct StepEstimate {
  double step = 0.0;             ///< h [s]
  double observer_mode = 0.0;    ///< [1/s], 0 with the exact sign
  double inertia_bound = 0.0;    ///< lambda_min bound of the estimated inertia used for it
  double controller_mode = 0.0;  ///< [1/s]
  double fastest_mode = 0.0;     ///< |lambda| [1/s]
  double h_max = 0.0;            ///< 2.785 / |lambda| [s]
  bool exact_sign = false;       ///< some robot uses the discontinuous sign
  // Sampled-data control: `step` is then the controller's integration step (period /
  // observer_substeps), and the torque held over a period T adds a discrete loop whose fastest
  // mode K / lambda_min(H) of the true arm is stable only for that mode times T below 2.
  bool sampled = false;
  double period = 0.0;     ///< T [s] (sampled)
  double hold_mode = 0.0;  ///< max over robots of K_max / lambda_min(H_true) [1/s] (sampled)
  int hold_robot = 0;      ///< the robot of hold_mode
};

struct PreflightReport {
  std::string scenario;  ///< name
  std::string source_file;
  int robots = 0;
  int edges = 0;
  GraphProperties graph;
  bool theorem1 = false;  ///< spanning tree and no delays
  bool theorem2 = false;  ///< strongly connected (delays allowed)
  StepEstimate step;
  double max_c1_deviation = 0.0;      ///< max |xhat0 - q0| [rad]
  double max_c2_ratio = 0.0;          ///< max |vhat0 - v0| / lambda1 (< 1: in the patch)
  double min_parameter_margin = 0.0;  ///< worst Property-1 margin of the true parameters
  std::vector<Finding> findings;

  int count(Severity severity) const;
  bool ok() const { return count(Severity::Error) == 0; }
  /// First finding with this code, or nullptr.
  const Finding* find(const std::string& code) const;
};

/// RK4's stability limit on the negative real axis, |h lambda| <= 2.785.
inline constexpr double kRk4RealAxisLimit = 2.785;
/// Largest step at which the exact (discontinuous) sign still behaves (SPEC 8.3).
inline constexpr double kExactSignMaxStep = 1e-4;

/// With `realtime` (a run against the wall clock, docs/hardware.md "Real-time mode") the
/// report also says what real time adds: it needs sampled-data control (an error otherwise),
/// and a zero-delay edge is at least one period late, every sample (a warning per edge).
PreflightReport preflight(const Scenario& scenario, bool realtime = false);

/// The report as readable text (several lines, ending with the verdict).
std::string format_report(const PreflightReport& report);

/// Exit status of consensus-check finding errors, and of a program that refuses a scenario
/// failing the pre-flight check (the project's one table, consensus/exit_code/exit_code.hpp).
inline constexpr int kPreflightRefused = exit_code::kPreflightFailed;

/// The gate of consensus-sim and consensus-launch: runs the pre-flight check, prints its
/// warnings and errors to stderr as "program: severity: message [code]", and returns false
/// (after saying so) if it found errors and `ignore_errors` is not set. Exit with
/// kPreflightRefused then.
bool preflight_gate(const Scenario& scenario, bool ignore_errors, const std::string& program,
                    bool realtime = false);

}  // namespace consensus::scenario
