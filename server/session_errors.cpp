#include "server/session_errors.h"

namespace deform::server {
namespace {

const char* codeOf(SessionConflict::Kind kind) {
  switch (kind) {
    case SessionConflict::Kind::PinsNotSet: return "pins_not_set";
    case SessionConflict::Kind::HandlesNotSet: return "handles_not_set";
    case SessionConflict::Kind::WeightsPending: return "weights_pending";
    case SessionConflict::Kind::TooManyPoses: return "too_many_poses";
    case SessionConflict::Kind::Superseded: return "superseded";
  }
  return "internal";
}

const char* codeOf(StorageFailure::Kind kind) {
  return kind == StorageFailure::Kind::DiskFull ? "insufficient_storage" : "storage_unavailable";
}

}  // namespace

SessionConflict::SessionConflict(Kind kind, const std::string& message,
                                 std::optional<std::string> field)
    : CodedError(codeOf(kind), message, std::move(field)), kind_(kind) {}

StorageFailure::StorageFailure(Kind kind, const std::string& message)
    : CodedError(codeOf(kind), message), kind_(kind) {}

}  // namespace deform::server
