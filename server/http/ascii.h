#pragma once
/// ASCII helpers of the HTTP layer: field names and transfer codings compare
/// case-insensitively, and escapes and chunk sizes are hexadecimal.

#include <algorithm>
#include <cctype>
#include <string>
#include <string_view>

namespace deform::server::http {

/// `text` with A–Z lowered.
inline std::string lowered(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

/// Whether a and b are equal but for the case of ASCII letters.
inline bool sameName(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

/// The value of a hexadecimal digit, or −1.
inline int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace deform::server::http
