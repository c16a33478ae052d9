#pragma once
/// How deform-server writes its log: readable text lines, or one JSON object
/// per line for log shippers.

#include <string>

namespace deform::server {

enum class LogFormat { Text, Json };

/// Sets the default logger's format. JSON lines are
///   {"time": "2026-12-12T10:40:16.123Z", "level": "info", "message": "..."}
/// with the message escaped (RFC 8259), one per line, UTC.
void configureLogging(LogFormat format);

/// `text` as the inside of a JSON string: quotes, backslashes and control
/// characters escaped.
std::string jsonEscaped(const std::string& text);

}  // namespace deform::server
