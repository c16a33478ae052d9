#pragma once
/// Turning a session read back from a store into a live session.

#include <filesystem>
#include <memory>
#include <string>

#include "server/session.h"
#include "server/session_file.h"

namespace deform::server {

/// Whether `text` is a session id: 32 lowercase hex digits.
bool isSessionId(const std::string& text);

/// Checks a record against its own mesh and turns it into a session.
/// @param weightsFile    where the record's weights are stored
/// @param imageFile      where the record's image is stored
/// @param imageChecksum  set to the checksum of the image the session got
///                       ("" when it got none)
/// @throws std::exception on anything inconsistent; weights that cannot be
///         used are only warned about (the session keeps its handles, without
///         weights), and so is an image (the shape is then drawn flat)
std::shared_ptr<Session> restoreSession(SessionRecord record,
                                        const std::filesystem::path& weightsFile,
                                        const std::filesystem::path& imageFile,
                                        std::string& imageChecksum);

}  // namespace deform::server
