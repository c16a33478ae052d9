#include "server/store/store.h"

#include <cerrno>

#include "server/store/file_store.h"

namespace deform::server {

StorageFailure storageFailureOf(const StorageError& e) {
  if (e.error == ENOSPC || e.error == EDQUOT)
    return StorageFailure(StorageFailure::Kind::DiskFull,
                          "the server's disk is full: the change was not stored, and not made (" +
                              std::string(e.what()) + ")");
  return StorageFailure(StorageFailure::Kind::Unavailable,
                        "the server cannot write to its disk: the change was not stored, and not "
                        "made (" + std::string(e.what()) + "); retry later");
}

std::unique_ptr<Store> openStore(const SessionStoreOptions& options) {
  return std::make_unique<FileStore>(options);
}

}  // namespace deform::server
