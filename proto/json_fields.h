#pragma once
/// Reading members of a parsed JSON request, with errors that name the
/// offending value by its JSON pointer. Shared by the codecs; not part of the
/// wire format itself.

#include <Eigen/Core>
#include <initializer_list>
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

/// `pointer` + "/" + key with the key escaped as RFC 6901 says ("~" → "~0",
/// "/" → "~1"), for member names that came from the request.
std::string escapedMember(const std::string& pointer, const std::string& key);

/// Rejects a member of `object` that is not one of `known`: a misspelt
/// option ("iteration", "target") would otherwise be answered as if it were
/// absent. Objects keep their members sorted, so the member named is the
/// first unknown one in that order. O(#members · #known).
/// @param object   a JSON object (anything else passes: callers check types)
/// @param pointer  its JSON pointer ("" for the body, "/pins/3")
/// @param what     the object in the message ("the body", "a pin")
/// @throws ApiError 400 invalid_field "<pointer>/<member>", the message
///         saying it is not a known member of `what` and suggesting the
///         nearest known name when one is close (or listing them all)
void requireKnownMembers(const Json& object, const std::string& pointer, const char* what,
                         std::initializer_list<const char*> known);

/// The known name nearest to `name` (fewest edits: insertions, deletions,
/// substitutions or swaps of neighbours, ignoring ASCII case) among those
/// close enough to be a likely misspelling: at most two edits and fewer than
/// half of `name`'s letters, or one of the two a prefix of the other of at
/// least three letters, or a shared prefix of at least four letters and half
/// of the shorter name. Nothing otherwise, or for a name over 64 bytes.
std::optional<std::string> nearestName(const std::string& name,
                                       std::initializer_list<const char*> known);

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
