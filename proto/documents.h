#pragma once
/// The OpenAPI document and JSON Schemas of the API, embedded at build time
/// from proto/openapi.json and proto/schemas/*.json.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace deform::proto {

/// The text of a document: "openapi.json" or "schemas/<name>.json"
/// (e.g. "schemas/deform_request.json"); nothing for any other name.
std::optional<std::string_view> document(std::string_view name);

/// Names of all embedded documents, "openapi.json" first.
std::vector<std::string> documentNames();

}  // namespace deform::proto
