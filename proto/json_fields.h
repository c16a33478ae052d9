#pragma once
/// Reading members of a parsed JSON request, with errors that name the
/// offending value by its JSON pointer. Shared by the codecs; not part of the
/// wire format itself.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "proto/json_text.h"

namespace deform::proto::fields {

/// `pointer` + "/" + index.
std::string at(const std::string& pointer, std::size_t index);
/// `pointer` + "/" + key.
std::string member(const std::string& pointer, const char* key);

/// @throws ApiError 400 invalid_field `pointer` unless `value` is an array
const Json& requireArray(const Json& value, const std::string& pointer);
/// @throws ApiError 400 invalid_field `pointer` ("<what> must be a JSON object")
void requireObject(const Json& value, const std::string& pointer, const char* what);

/// The member, or null when absent.
const Json* find(const Json& object, const char* key);
/// The member.
/// @throws ApiError 400 invalid_field "<pointer>/<key>" when absent
const Json& require(const Json& object, const char* key, const std::string& pointer);

/// The value as an int, or nothing when it is an integer outside the int
/// range. The caller has checked is_number_integer().
std::optional<int> asInt(const Json& value);

/// A finite number.
/// @throws ApiError 400 invalid_field `pointer` on a non-number; 422
///         invalid_geometry on a non-finite one
double number(const Json& value, const std::string& pointer);

/// `[x, y]`, finite.
/// @throws ApiError 400 invalid_field `pointer` on a non-array or a wrong
///         length, "<pointer>/k" on a non-number; 422 on a non-finite number
Eigen::Vector2d point(const Json& value, const std::string& pointer);

/// A number for an error message, as printf's %g writes it ("0.5", "1e-06").
std::string formatNumber(double value);

/// `"a", "b"` for error messages.
std::string quotedList(const std::vector<std::string>& names);

/// A string that must be one of `choices`; returns the index of the choice.
/// @throws ApiError 400 invalid_field `pointer`, the message listing the choices
std::size_t choice(const Json& value, const std::string& pointer,
                   const std::vector<std::string>& choices);

}  // namespace deform::proto::fields
