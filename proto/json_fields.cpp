#include "proto/json_fields.h"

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
