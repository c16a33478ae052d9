#pragma once
/// Sessions as FileStore kept them, one JSON file per session in
/// <dataDir>/shapes/ (server/session_file.h): <id>.json, with <id>.weights
/// and <id>.image beside it, <id>.deleted tombstones of deleted ones and
/// .tmp leftovers of interrupted writes. FileMedium reads them once and
/// converts each into its own layout.

#include <filesystem>
#include <set>
#include <string>

#include "server/store/medium.h"

namespace deform::server::legacy {

/// Whether `id` has a session file and no tombstone. Two stats.
bool stored(const std::filesystem::path& shapes, const std::string& id);

/// Adds the ids of the stored sessions (stored() ones) to `ids`. O(entries).
void collectIds(const std::filesystem::path& shapes, std::set<std::string>& ids);

/// Reads a session whole, as a medium stores it (version 1). Weights that
/// are missing or do not match the checksum the session file records, a
/// picture that does not, and poses that do not read are left out and
/// named in `damage`.
/// @throws std::exception when the session file does not parse or its mesh
///         does not validate
StoredSession load(const std::filesystem::path& shapes, const std::string& id);

/// Removes the session's files (not its tombstone). Best effort.
void removeFiles(const std::filesystem::path& shapes, const std::string& id);

/// Moves the session's files to `folder`, for inspection.
void quarantine(const std::filesystem::path& shapes, const std::string& id,
                const std::filesystem::path& folder);

}  // namespace deform::server::legacy
