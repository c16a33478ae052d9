#pragma once
/// Turning a session read back from a store into a live session.

#include <memory>
#include <string>

#include "server/session.h"
#include "server/store/medium.h"

namespace deform::server {

/// Whether `text` is a session id: 32 lowercase hex digits.
bool isSessionId(const std::string& text);

/// Checks a stored session against its own mesh and turns it into a live
/// session (its deformers are built by the first deform).
/// @throws std::exception on anything inconsistent; weights that cannot be
///         used are only warned about (the session keeps its handles, without
///         weights), and so is a picture (the shape is then drawn flat)
std::shared_ptr<Session> restoreSession(StoredSession stored);

}  // namespace deform::server
