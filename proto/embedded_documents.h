#pragma once
/// The table that CMake generates from the document files (build-time only;
/// use documents.h).

#include <cstddef>
#include <string_view>

namespace deform::proto::detail {

struct EmbeddedDocument {
  std::string_view name;
  std::string_view text;
};

extern const EmbeddedDocument kEmbeddedDocuments[];
extern const std::size_t kEmbeddedDocumentCount;

}  // namespace deform::proto::detail
