#pragma once
/// JSON text: parsing request bodies, with the location of what went wrong,
/// and serializing responses.

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace deform::proto {

using Json = nlohmann::json;

/// Parses a JSON document. O(size of text).
/// @throws ApiError 400 malformed_json (field "", the whole body; the message
///         gives line and column) when the text is not JSON, or 422 invalid_geometry
///         naming the value (e.g. "/targets/3/1") when a number overflows a
///         double (1e999): JSON has no infinities, so such a number can only
///         mean a non-finite coordinate; 400 invalid_field at a member whose
///         key appears twice in its object; 413 payload_too_large at the
///         array with more than 4 million elements, or past 32 million values
///         in all (the parse stops there, so memory stays bounded).
Json parseJson(std::string_view text);

/// A key as one JSON-pointer token: "~" → "~0", "/" → "~1" (RFC 6901).
std::string escapePointerToken(const std::string& token);

/// Serializes a document for the wire (compact); invalid UTF-8 is replaced,
/// never thrown on.
std::string dumpJson(const Json& value);

}  // namespace deform::proto
