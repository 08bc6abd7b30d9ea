#pragma once
// The one exception type for failures reported by the Cyclone DDS C API.
#include <cstdint>
#include <stdexcept>
#include <string>

#include "consensus/error/error.hpp"

namespace consensus::dds {

/// Cyclone return codes (dds_return_t), mirrored so that callers need not include dds.h.
/// error.cpp checks them against DDS_RETCODE_* at compile time.
namespace retcode {
inline constexpr std::int32_t kOk = 0;
inline constexpr std::int32_t kError = -1;
inline constexpr std::int32_t kUnsupported = -2;
inline constexpr std::int32_t kBadParameter = -3;
inline constexpr std::int32_t kPreconditionNotMet = -4;
inline constexpr std::int32_t kOutOfResources = -5;
inline constexpr std::int32_t kNotEnabled = -6;
inline constexpr std::int32_t kImmutablePolicy = -7;
inline constexpr std::int32_t kInconsistentPolicy = -8;
inline constexpr std::int32_t kAlreadyDeleted = -9;
inline constexpr std::int32_t kTimeout = -10;
inline constexpr std::int32_t kNoData = -11;
inline constexpr std::int32_t kIllegalOperation = -12;
}  // namespace retcode

/// dds_strretcode(code), e.g. "Precondition Not Met".
std::string retcode_text(std::int32_t code);

/// A failed Cyclone call: the return code, its text and what was being done.
/// what() reads "<operation>: <text> (<code>)". A run failure (error::Kind::Failure).
class Error : public error::Error {
 public:
  Error(std::int32_t code, std::string operation);

  std::int32_t code() const noexcept { return code_; }
  const std::string& operation() const noexcept { return operation_; }
  const std::string& code_text() const noexcept { return code_text_; }

 private:
  std::int32_t code_;
  std::string operation_;
  std::string code_text_;
};

}  // namespace consensus::dds
