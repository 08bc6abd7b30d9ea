#include "consensus/error/error.hpp"

#include <utility>

#include "consensus/exit_code/exit_code.hpp"

namespace consensus::error {

int exit_status(Kind kind) noexcept {
  switch (kind) {
    case Kind::BadInput:
      return exit_code::kBadInput;
    case Kind::PreflightRefused:
      return exit_code::kPreflightFailed;
    case Kind::Failure:
      return exit_code::kFailure;
    case Kind::StoppedByOther:
      return exit_code::kStoppedByOther;
    case Kind::Interrupted:
      return exit_code::kInterrupted;
  }
  return exit_code::kFailure;
}

const char* kind_name(Kind kind) noexcept {
  switch (kind) {
    case Kind::BadInput:
      return "bad input";
    case Kind::PreflightRefused:
      return "pre-flight refused";
    case Kind::Failure:
      return "failure";
    case Kind::StoppedByOther:
      return "stopped by another process";
    case Kind::Interrupted:
      return "interrupted";
  }
  return "failure";
}

std::string context_prefix(const Context& context) {
  std::string text;
  if (context.robot >= 0) {
    text = "robot " + std::to_string(context.robot);
    if (!context.subject.empty()) text += " (" + context.subject + ")";
    text += ": ";
  }
  const FilePosition& at = context.position;
  if (!at.file.empty()) {
    text += at.file;
    if (at.line > 0) text += ":" + std::to_string(at.line) + ":" + std::to_string(at.column);
    text += ": ";
  }
  if (!at.field.empty()) text += at.field + ": ";
  return text;
}

Error::Error(Kind kind, std::string detail, Context context)
    : std::runtime_error(context_prefix(context) + detail),
      kind_(kind),
      detail_(std::move(detail)),
      context_(std::move(context)) {}

int exit_status_of(const std::exception& e) noexcept {
  if (const auto* error = dynamic_cast<const Error*>(&e)) return error->exit_status();
  return exit_code::kFailure;
}

std::string naming_robot(const std::exception& e, int robot) {
  if (const auto* error = dynamic_cast<const Error*>(&e); error && error->robot() == robot)
    return e.what();
  return "robot " + std::to_string(robot) + ": " + e.what();
}

}  // namespace consensus::error
