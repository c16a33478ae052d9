#include "proto/json_fields.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>

#include "proto/errors.h"

namespace deform::proto::fields {

std::string at(const std::string& pointer, std::size_t index) {
  return pointer + "/" + std::to_string(index);
}

std::string member(const std::string& pointer, const char* key) { return pointer + "/" + key; }

std::string escapedMember(const std::string& pointer, const std::string& key) {
  return pointer + "/" + escapePointerToken(key);
}

namespace {

/// Longest member name quoted whole in a message, in bytes.
constexpr std::size_t kQuotedNameBytes = 64;
/// Longest name compared with the known ones (the distance is O(n·m)).
constexpr std::size_t kComparedNameBytes = 64;

/// `name` for a message: cut after kQuotedNameBytes at a character
/// boundary, so that a long member name cannot make a long error.
std::string quotedName(const std::string& name) {
  if (name.size() <= kQuotedNameBytes) return "\"" + name + "\"";
  std::size_t end = kQuotedNameBytes;
  while (end > 0 && (static_cast<unsigned char>(name[end]) & 0xC0) == 0x80) --end;
  return "\"" + name.substr(0, end) + "…\"";
}

char lower(char c) { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); }

/// Optimal string alignment distance (Levenshtein with swaps of neighbours),
/// ignoring ASCII case.
std::size_t editDistance(const std::string& a, const std::string& b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::size_t> previous(m + 1), current(m + 1), beforePrevious(m + 1);
  for (std::size_t j = 0; j <= m; ++j) previous[j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    current[0] = i;
    for (std::size_t j = 1; j <= m; ++j) {
      const bool same = lower(a[i - 1]) == lower(b[j - 1]);
      current[j] =
          std::min({previous[j] + 1, current[j - 1] + 1, previous[j - 1] + (same ? 0 : 1)});
      if (i > 1 && j > 1 && lower(a[i - 1]) == lower(b[j - 2]) &&
          lower(a[i - 2]) == lower(b[j - 1]))
        current[j] = std::min(current[j], beforePrevious[j - 2] + 1);
    }
    std::swap(beforePrevious, previous);
    std::swap(previous, current);
  }
  return previous[m];
}

/// Length of the longest common prefix, ignoring ASCII case.
std::size_t commonPrefix(const std::string& a, const std::string& b) {
  std::size_t n = 0;
  while (n < a.size() && n < b.size() && lower(a[n]) == lower(b[n])) ++n;
  return n;
}

}  // namespace

std::optional<std::string> nearestName(const std::string& name,
                                       std::initializer_list<const char*> known) {
  if (name.empty() || name.size() > kComparedNameBytes) return std::nullopt;
  std::optional<std::string> best;
  std::size_t bestDistance = std::numeric_limits<std::size_t>::max();
  for (const char* candidate : known) {
    const std::string k = candidate;
    const std::size_t distance = editDistance(name, k);
    const std::size_t shorter = std::min(name.size(), k.size());
    const std::size_t shared = commonPrefix(name, k);
    const bool close = distance <= 2 && 2 * distance < name.size();
    // One a prefix of the other ("iter", "targets_"), or a long shared stem
    // ("rotation" and "rotate").
    const bool prefix = shared == shorter && shorter >= 3;
    const bool stem = shared >= 4 && 2 * shared >= shorter;
    if ((close || prefix || stem) && distance < bestDistance) {
      bestDistance = distance;
      best = k;
    }
  }
  return best;
}

void requireKnownMembers(const Json& object, const std::string& pointer, const char* what,
                         std::initializer_list<const char*> known) {
  if (!object.is_object()) return;
  for (const auto& item : object.items()) {
    const std::string& key = item.key();
    const bool listed =
        std::any_of(known.begin(), known.end(), [&](const char* k) { return key == k; });
    if (listed) continue;
    std::string message = quotedName(key) + " is not a known member of " + what;
    if (const auto nearest = nearestName(key, known)) {
      message += "; did you mean \"" + *nearest + "\"?";
    } else {
      std::string list;
      for (const char* k : known) list += (list.empty() ? "\"" : ", \"") + std::string(k) + "\"";
      message += " (known: " + list + ")";
    }
    throw invalidField(escapedMember(pointer, key), message);
  }
}

const Json& requireArray(const Json& value, const std::string& pointer) {
  if (!value.is_array()) throw invalidField(pointer, "must be an array");
  return value;
}

void requireObject(const Json& value, const std::string& pointer, const char* what) {
  if (!value.is_object()) throw invalidField(pointer, std::string(what) + " must be a JSON object");
}

const Json* find(const Json& object, const char* key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

const Json& require(const Json& object, const char* key, const std::string& pointer) {
  const Json* value = find(object, key);
  if (!value) throw invalidField(member(pointer, key), std::string("\"") + key + "\" is required");
  return *value;
}

std::optional<int> asInt(const Json& value) {
  if (value.is_number_unsigned()) {
    const auto n = value.get<std::uint64_t>();
    if (n > static_cast<std::uint64_t>(std::numeric_limits<int>::max())) return std::nullopt;
    return static_cast<int>(n);
  }
  const auto n = value.get<std::int64_t>();
  if (n < std::numeric_limits<int>::min() || n > std::numeric_limits<int>::max())
    return std::nullopt;
  return static_cast<int>(n);
}

double number(const Json& value, const std::string& pointer) {
  if (!value.is_number()) throw invalidField(pointer, "must be a number");
  const double x = value.get<double>();
  if (!std::isfinite(x)) throw invalidGeometry(pointer, "must be finite");
  return x;
}

Eigen::Vector2d point(const Json& value, const std::string& pointer) {
  if (!value.is_array() || value.size() != 2)
    throw invalidField(pointer, "must be an array [x, y]");
  Eigen::Vector2d p;
  for (int k = 0; k < 2; ++k) {
    const Json& c = value[static_cast<std::size_t>(k)];
    if (!c.is_number()) throw invalidField(at(pointer, k), "must be a number");
    p[k] = c.get<double>();
    if (!std::isfinite(p[k])) throw invalidGeometry(at(pointer, k), "coordinates must be finite");
  }
  return p;
}

std::string formatNumber(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

std::string quotedList(const std::vector<std::string>& names) {
  std::string list;
  for (const auto& name : names) list += (list.empty() ? "\"" : ", \"") + name + "\"";
  return list;
}

std::size_t choice(const Json& value, const std::string& pointer,
                   const std::vector<std::string>& choices) {
  if (value.is_string()) {
    const auto& text = value.get_ref<const std::string&>();
    for (std::size_t i = 0; i < choices.size(); ++i)
      if (text == choices[i]) return i;
  }
  throw invalidField(pointer, "must be one of " + quotedList(choices));
}

}  // namespace deform::proto::fields
