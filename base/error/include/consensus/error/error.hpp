#pragma once
// The project's one exception base, as libfranka's franka::Exception: every exception the
// project's libraries throw for a cause a user must hear of derives from Error (the standard
// library's own logic_error/invalid_argument remain for programming errors: a negative delay
// handed to a constructor). An Error has
//   - a kind: the few causes the programs tell apart, each with its exit status from the one
//     table (base/exit_code), so every main() maps any exception to its status the same way
//     (exit_status_of);
//   - a detail: what went wrong, in words;
//   - a context, added once where it is known: the robot it concerns, or a position in an input
//     file. what() is the context followed by the detail ("robot 2 (link): sent no state",
//     "run.yaml:3:7: graph.delay: must be >= 0"); naming_robot() adds a robot to a message
//     that does not carry it yet, so no caller inspects a message's text to decide that.
#include <exception>
#include <stdexcept>
#include <string>

namespace consensus::error {

/// The causes the programs distinguish, each with its exit status (exit_status).
enum class Kind {
  BadInput,          ///< nothing ran: a bad file, option or --out (exit_code::kBadInput)
  PreflightRefused,  ///< the pre-flight check found errors; nothing ran (kPreflightFailed)
  Failure,           ///< the run failed while it ran (kFailure)
  StoppedByOther,    ///< another process failed or went silent (kStoppedByOther)
  Interrupted,       ///< SIGINT/SIGTERM (kInterrupted)
};

/// The exit status of `kind` in base/exit_code's table.
int exit_status(Kind kind) noexcept;
/// "bad input", "pre-flight refused", "failure", "stopped by another process", "interrupted".
const char* kind_name(Kind kind) noexcept;

/// Where an input problem is: a file, a 1-based line and column (0: unknown), a field path.
struct FilePosition {
  std::string file;
  int line = 0;
  int column = 0;
  std::string field;  ///< "" = the file as a whole
};

/// What an Error concerns, when known where it is thrown.
struct Context {
  int robot = -1;       ///< the robot it concerns (-1: none)
  std::string subject;  ///< the robot's side said in brackets ("link", "127.0.0.1:7400"); optional
  FilePosition position;
};

class Error : public std::runtime_error {
 public:
  Error(Kind kind, std::string detail, Context context = {});

  Kind kind() const noexcept { return kind_; }
  int exit_status() const noexcept { return error::exit_status(kind_); }
  /// The message without its context.
  const std::string& detail() const noexcept { return detail_; }
  const Context& context() const noexcept { return context_; }
  /// -1 when the error names no robot.
  int robot() const noexcept { return context_.robot; }

 private:
  Kind kind_;
  std::string detail_;
  Context context_;
};

/// The context's words before the detail: "robot 2: ", "robot 2 (link): ",
/// "file:3:7: field: ", "file: " (no position), "" (no context).
std::string context_prefix(const Context& context);

/// The exit status for any exception a main() catches: an Error's kind's, kFailure otherwise.
int exit_status_of(const std::exception& e) noexcept;

/// e.what() naming robot `robot` exactly once: as it is when e is an Error about that robot,
/// "robot N: " + e.what() otherwise.
std::string naming_robot(const std::exception& e, int robot);

}  // namespace consensus::error
