#pragma once
/// Typed errors thrown by the geometry core.
///
/// The core never knows about HTTP or JSON. Errors carry a `location`: a
/// slash-separated path relative to the input the function was given, e.g.
/// "triangles/12" for the 13th triangle of a mesh or "3" for the 4th pin.
/// The wire layer prefixes it to form a JSON pointer into the request.

#include <stdexcept>
#include <string>

namespace deform {

/// Input that cannot be used: out-of-range index, NaN, degenerate or
/// non-manifold mesh, a point outside the shape, a wrong array size.
class InvalidInput : public std::runtime_error {
 public:
  explicit InvalidInput(const std::string& message, std::string location = {})
      : std::runtime_error(message), location_(std::move(location)) {}
  /// Slash-separated path of the offending element ("" when not applicable).
  const std::string& location() const noexcept { return location_; }

 private:
  std::string location_;
};

/// Input over a size limit the caller set (a mesh text with more vertices
/// than a server accepts), refused as soon as the limit is passed, before the
/// rest is read.
class TooLarge : public std::runtime_error {
 public:
  explicit TooLarge(const std::string& message, std::string location = {})
      : std::runtime_error(message), location_(std::move(location)) {}
  const std::string& location() const noexcept { return location_; }

 private:
  std::string location_;
};

/// A numerical routine failed on input that passed validation
/// (e.g. a factorization reported a non-positive pivot).
class NumericalFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Prefixes `prefix` to the location of an InvalidInput, keeping the message.
/// join("pins", "3/point") == "pins/3/point"; either part may be empty.
inline std::string joinLocation(const std::string& prefix, const std::string& rest) {
  if (prefix.empty()) return rest;
  if (rest.empty()) return prefix;
  return prefix + "/" + rest;
}

}  // namespace deform
