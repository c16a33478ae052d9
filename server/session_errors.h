#pragma once
/// Typed errors of sessions and their store. They name their error code
/// (proto/errors.h) and leave the HTTP status to proto::describeError's
/// table, so that no session or store code chooses a status.

#include <optional>
#include <string>

#include "proto/errors.h"

namespace deform::server {

/// A request that the session's current state does not allow.
class SessionConflict : public proto::CodedError {
 public:
  enum class Kind {
    /// A deform before pins are set.
    PinsNotSet,
    /// Skinning weights asked for before handles are set.
    HandlesNotSet,
    /// Skinning weights asked for while they are being computed.
    WeightsPending,
    /// A new stored pose past the most a session keeps.
    TooManyPoses,
    /// Another server sharing the store changed or deleted the session since
    /// this one read it.
    Superseded,
  };

  SessionConflict(Kind kind, const std::string& message,
                  std::optional<std::string> field = std::nullopt);
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

/// A change (or a new session) that could not be written, and was not made.
class StorageFailure : public proto::CodedError {
 public:
  enum class Kind {
    /// The disk is full (or over its quota).
    DiskFull,
    /// Any other I/O error; a retry may succeed.
    Unavailable,
  };

  StorageFailure(Kind kind, const std::string& message);
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

}  // namespace deform::server
