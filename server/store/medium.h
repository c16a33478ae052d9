#pragma once
/// What keeps sessions across restarts and shares them between replicas: a
/// directory (FileMedium) or a PostgreSQL database (PgMedium). The session
/// table in front of it (CachedStore) holds live sessions; a medium holds
/// their parts, each written on its own when it changes.
///
/// Every session has a version, 1 when it is inserted and one more with
/// every write. A write names the version it was computed from and is made
/// only if that is still the stored one (compare and swap), so a replica
/// holding a stale copy can never write over a newer change: it is told
/// Superseded and reads the session again.

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"
#include "core/skinning/handles.h"
#include "proto/skinning_codec.h"

namespace deform::server {

/// What `GET /v1/shapes` lists of a session, stored with it so that a page
/// of the listing reads no mesh.
struct SessionSummary {
  std::string id;
  std::string name;
  int vertexCount = 0;
  int triangleCount = 0;
  int components = 0;
};

/// A handle set's weights as stored.
struct StoredWeights {
  /// #V×#H.
  Eigen::MatrixXd weights;
  proto::WeightsReport report;
};

/// A new session, as Medium::insert stores it (version 1).
struct NewSession {
  SessionSummary summary;
  /// The validated rest mesh (#V×2, #F×3).
  const Mesh2* mesh = nullptr;
  /// The uploaded picture's bytes as they came (any format decodeImage
  /// reads); empty for a shape made from a mesh.
  std::string_view image;
  /// Exempt from idle expiry (the sample shape).
  bool keep = false;
};

/// A session read back whole, not yet checked against its mesh
/// (restoreSession does that).
struct StoredSession {
  std::uint64_t version = 0;
  SessionSummary summary;
  Mesh2 mesh;
  /// The picture's bytes as uploaded; empty when none.
  std::string image;
  bool keep = false;
  std::vector<MeshPin> pins;
  /// #V×2; empty when none was stored or it could not be read (a checksum
  /// mismatch, named in `damage`): the caller uses the rest pose.
  Eigen::MatrixX2d pose;
  bool poseFromDeform = false;
  std::vector<Handle> handles;
  /// The weights of `handles`; absent when they were not stored (yet) or
  /// could not be read (named in `damage`): the caller recomputes them.
  std::optional<StoredWeights> weights;
  /// Stored poses by name (#V×2 each, not yet checked against the mesh).
  /// One that cannot be read is left out and named in `damage`.
  std::map<std::string, Eigen::MatrixX2d> poses;
  /// What could not be read and was left out, for the caller to log.
  std::vector<std::string> damage;
  /// The names of the stored poses among it, for the caller to remove.
  std::vector<std::string> damagedPoses;
};

/// What a write changes. Null members are left as stored; the others replace
/// what is stored (handles together with their weights).
struct SessionDelta {
  const std::vector<MeshPin>* pins = nullptr;
  /// With poseFromDeform.
  const Eigen::MatrixX2d* pose = nullptr;
  bool poseFromDeform = false;
  /// With `weights` (null: the handles have no weights yet, and any stored
  /// weights are dropped).
  const std::vector<Handle>* handles = nullptr;
  /// Only the weights changed (the handles did not): `weights` replaces the
  /// stored ones (null drops them). Ignored when `handles` is set.
  bool weightsOnly = false;
  const StoredWeights* weights = nullptr;
  /// Stored poses added or replaced (non-null) and removed (null), by name.
  std::map<std::string, const Eigen::MatrixX2d*> poses;

  bool empty() const {
    return !pins && !pose && !handles && !weightsOnly && poses.empty();
  }
};

/// One page of the listing, in id order.
struct SummaryPage {
  std::vector<SessionSummary> sessions;
  /// The id to pass as `after` for the next page; empty on the last page.
  std::string next;
};

/// Where sessions are kept. Every member function may be called
/// concurrently, also for the same session; the CachedStore in front of it
/// serializes the writes of each session it holds, and other replicas are
/// kept apart by the versions.
///
/// Errors: a medium that cannot be read or written (a full disk, a database
/// that is down) throws StorageError (server/session_file.h) with the errno
/// that says which (ENOSPC/EDQUOT: full; anything else: unavailable); a
/// stored session that is damaged beyond its pose, weights and stored poses
/// (its mesh does not read back) throws DamagedSession.
class Medium {
 public:
  virtual ~Medium() = default;

  /// Stores a new session at version 1.
  /// @throws StorageError; nothing is left behind
  virtual void insert(const NewSession& session) = 0;

  /// Reads a session whole; nullopt when there is none (never stored,
  /// removed, or expired).
  virtual std::optional<StoredSession> read(const std::string& id) = 0;

  enum class Outcome {
    Written,     ///< stored; the version is one more
    Superseded,  ///< the stored version is not `version`: nothing written
    Gone,        ///< there is no such session (removed): nothing written
  };
  /// Writes `delta` if the stored version is `version`, in one transaction
  /// (all of it or none of it is seen by readers), and makes the stored
  /// version `version + 1`.
  virtual Outcome write(const std::string& id, std::uint64_t version,
                        const SessionDelta& delta) = 0;

  /// Removes a session for good: no replica reads it again.
  /// @return false when there was none
  virtual bool remove(const std::string& id) = 0;

  /// Whether the stored session is no longer at `version` (another replica
  /// wrote or removed it). Called on every lookup, so it must be cheap: a
  /// stat, or a notification already received.
  virtual bool changedSince(const std::string& id, std::uint64_t version) = 0;

  /// Marks the session used now, for the idle expiry of every replica. Does
  /// not change its version. The caller limits how often it is called.
  virtual void touch(const std::string& id) = 0;

  /// Removes the sessions not marked used (insert, write, touch) within
  /// `idle`, except kept ones.
  /// @return their ids
  virtual std::vector<std::string> expire(std::chrono::seconds idle) = 0;

  /// Up to `limit` sessions with ids greater than `after` ("" for the
  /// first page), in id order.
  virtual SummaryPage list(std::size_t limit, const std::string& after) = 0;

  /// How many sessions are stored.
  virtual std::size_t count() = 0;

  /// Stores `value` under `key` if nothing is stored there, or if what is
  /// stored equals a non-empty `expected` (replacing a stale value); an
  /// empty `value` only reads.
  /// @return the value stored under `key` after the call ("" when none), so
  ///         that concurrent claims agree on one winner
  virtual std::string claim(const std::string& key, const std::string& value,
                            const std::string& expected = "") = 0;

  /// Takes or renews the lease `key` for `owner` until `ttl` from now,
  /// unless another owner holds it and it has not run out.
  /// @return whether `owner` holds it now
  virtual bool lease(const std::string& key, const std::string& owner,
                     std::chrono::seconds ttl) = 0;
  /// Gives a lease up, if `owner` holds it.
  virtual void release(const std::string& key, const std::string& owner) = 0;
};

/// A stored session whose mesh (or anything but its pose, weights and
/// stored poses) does not read back: it is set aside, not served.
struct DamagedSession : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace deform::server
