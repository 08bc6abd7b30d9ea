#include "consensus/dds/error.hpp"

#include "check.hpp"

namespace consensus::dds {

static_assert(retcode::kOk == DDS_RETCODE_OK);
static_assert(retcode::kError == DDS_RETCODE_ERROR);
static_assert(retcode::kUnsupported == DDS_RETCODE_UNSUPPORTED);
static_assert(retcode::kBadParameter == DDS_RETCODE_BAD_PARAMETER);
static_assert(retcode::kPreconditionNotMet == DDS_RETCODE_PRECONDITION_NOT_MET);
static_assert(retcode::kOutOfResources == DDS_RETCODE_OUT_OF_RESOURCES);
static_assert(retcode::kNotEnabled == DDS_RETCODE_NOT_ENABLED);
static_assert(retcode::kImmutablePolicy == DDS_RETCODE_IMMUTABLE_POLICY);
static_assert(retcode::kInconsistentPolicy == DDS_RETCODE_INCONSISTENT_POLICY);
static_assert(retcode::kAlreadyDeleted == DDS_RETCODE_ALREADY_DELETED);
static_assert(retcode::kTimeout == DDS_RETCODE_TIMEOUT);
static_assert(retcode::kNoData == DDS_RETCODE_NO_DATA);
static_assert(retcode::kIllegalOperation == DDS_RETCODE_ILLEGAL_OPERATION);

std::string retcode_text(std::int32_t code) { return dds_strretcode(code); }

Error::Error(std::int32_t code, std::string operation)
    : error::Error(error::Kind::Failure,
                   operation + ": " + retcode_text(code) + " (" + std::to_string(code) + ")"),
      code_(code),
      operation_(std::move(operation)),
      code_text_(retcode_text(code)) {}

}  // namespace consensus::dds
