#include "proto/documents.h"

#include "proto/embedded_documents.h"

namespace deform::proto {

std::optional<std::string_view> document(std::string_view name) {
  for (std::size_t i = 0; i < detail::kEmbeddedDocumentCount; ++i)
    if (detail::kEmbeddedDocuments[i].name == name) return detail::kEmbeddedDocuments[i].text;
  return std::nullopt;
}

std::vector<std::string> documentNames() {
  std::vector<std::string> names;
  for (std::size_t i = 0; i < detail::kEmbeddedDocumentCount; ++i)
    names.emplace_back(detail::kEmbeddedDocuments[i].name);
  return names;
}

}  // namespace deform::proto
