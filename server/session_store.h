#pragma once
/// The sessions the server serves: a Store (server/store/store.h) with its
/// background flusher, memory budget and idle expiry.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "server/session.h"
#include "server/store/expiry.h"
#include "server/store/flusher.h"
#include "server/store/memory_budget.h"
#include "server/store/store.h"

namespace deform::server {

/// The table of sessions, and their stored copies (openMedium picks where).
///
/// Creating a session stores it before returning, and so does persist()
/// (which the server calls for pin and handle sets and stored poses) and
/// commit(). Deforms only change the session in memory: a background thread
/// (Flusher) stores changed sessions about once per `flushInterval`, and the
/// destructor stores the rest, so no request waits for the disk on the drag
/// path.
class SessionStore {
 public:
  /// @throws std::filesystem::filesystem_error when the data directory cannot be created
  explicit SessionStore(SessionStoreOptions options);
  /// Stops the flusher and stores every changed session.
  ~SessionStore();
  SessionStore(const SessionStore&) = delete;
  SessionStore& operator=(const SessionStore&) = delete;

  /// Store::create.
  /// @throws StorageFailure when a file cannot be written
  std::shared_ptr<Session> create(std::string name, Mesh2 mesh, MeshReport report,
                                  std::shared_ptr<const ImageRgba8> image = nullptr,
                                  std::string_view encodedImage = {}, bool keep = false);
  /// Store::find: the session, or null; marks it used.
  std::shared_ptr<Session> find(const std::string& id) { return store_->find(id); }
  /// The session.
  /// @throws proto::ApiError 404 not_found
  std::shared_ptr<Session> get(const std::string& id);
  /// Store::holds.
  bool holds(const std::shared_ptr<Session>& session) const { return store_->holds(session); }
  /// Removes the session and its stored copy; false when there was none.
  bool remove(const std::string& id) { return store_->remove(id); }
  /// The sessions this process holds, in id order.
  std::vector<std::shared_ptr<Session>> list() const { return store_->list(); }
  std::size_t size() const { return store_->size(); }
  /// Store::page: every stored session, a page at a time.
  SummaryPage page(std::size_t limit, const std::string& after) {
    return store_->page(limit, after);
  }
  /// Store::claim, lease and release.
  std::string claim(const std::string& key, const std::string& value,
                    const std::string& expected = "") {
    return store_->claim(key, value, expected);
  }
  bool lease(const std::string& key, const std::string& owner, std::chrono::seconds ttl) {
    return store_->lease(key, owner, ttl);
  }
  void release(const std::string& key, const std::string& owner) { store_->release(key, owner); }
  /// Whether sessions outlive this process (a directory or a database).
  bool persistent() const { return store_->persistent(); }
  /// Store::setLoadHook.
  void setLoadHook(Store::LoadHook hook) { store_->setLoadHook(std::move(hook)); }

  /// MemoryBudget::trim.
  std::size_t trimToBudget() { return budget_.trim(*store_); }
  /// IdleExpiry::expire.
  std::size_t expireIdle() { return expiry_.expire(*store_); }
  /// Precomputations dropped by trimToBudget, and sessions expired, so far.
  std::uint64_t evictions() const { return budget_.evictions(); }
  std::uint64_t expirations() const { return expiry_.expirations(); }

  /// Stores every changed session now.
  void flush() { store_->flush(); }

  /// Stores the session of a stored change now (persist), and undoes the
  /// change when it cannot be written, so that what could not be stored is
  /// never visible.
  /// @throws StorageFailure (the change undone); SessionConflict Superseded
  ///         as persist does
  void commit(Session::Change& change);

  /// Stores this session now if it changed (atomically), for changes that
  /// must be stored before they are answered: pin and handle sets, weights,
  /// stored poses. Deforms are left to the flusher, off the drag path.
  /// @throws StorageError when it cannot be written; SessionConflict
  ///         Superseded when another replica changed or deleted it since
  ///         this one read it (this copy is then dropped)
  void persist(Session& session);

 private:
  std::unique_ptr<Store> store_;
  MemoryBudget budget_;
  IdleExpiry expiry_;
  /// Declared last: stopped first, while what it uses is still there.
  std::unique_ptr<Flusher> flusher_;
};

}  // namespace deform::server
