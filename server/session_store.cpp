#include "server/session_store.h"

#include <spdlog/spdlog.h>

#include "proto/errors.h"
#include "server/session_errors.h"
#include "server/session_file.h"

namespace deform::server {

SessionStore::SessionStore(SessionStoreOptions options)
    : store_(std::make_unique<Store>(openMedium(options), options.idleExpiry)),
      budget_(options.memoryBudgetBytes, options.residentBytes),
      expiry_(options.idleExpiry) {
  if (store_->persistent() || options.memoryBudgetBytes > 0 || options.idleExpiry.count() > 0)
    flusher_ = std::make_unique<Flusher>(*store_, options.flushInterval, [this] {
      expireIdle();
      trimToBudget();
    });
}

SessionStore::~SessionStore() {
  flusher_.reset();
  flush();
}

std::shared_ptr<Session> SessionStore::create(std::string name, Mesh2 mesh, MeshReport report,
                                              std::shared_ptr<const ImageRgba8> image,
                                              std::string_view encodedImage, bool keep) {
  return store_->create(std::move(name), std::move(mesh), std::move(report), std::move(image),
                        encodedImage, keep);
}

std::shared_ptr<Session> SessionStore::get(const std::string& id) {
  auto session = find(id);
  if (!session) throw proto::notFound("no shape with id \"" + id + "\"");
  return session;
}

void SessionStore::persist(Session& session) {
  if (store_->save(session)) return;
  if (!holds(session.shared_from_this()))
    throw SessionConflict(SessionConflict::Kind::Superseded,
                          "another server changed or deleted the shape " + session.id() +
                              " at the same time; its version was kept: read it and retry");
}

void SessionStore::commit(Session::Change& change) {
  Session& session = change.session();
  try {
    persist(session);
  } catch (const StorageError& e) {
    session.undo(change);
    spdlog::error("session {}: a change could not be stored and was undone: {}", session.id(),
                  e.what());
    throw storageFailureOf(e);
  }
}

}  // namespace deform::server
