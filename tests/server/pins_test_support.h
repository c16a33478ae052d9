#pragma once
/// Pins in the server's tests: printing them in a failed check.

#include <catch2/catch.hpp>
#include <sstream>
#include <string>

#include "core/mesh/pins.h"

namespace Catch {

/// A vertex pin prints as its index, a point pin as "triangle t (a, b, c)".
template <>
struct StringMaker<deform::MeshPin> {
  static std::string convert(const deform::MeshPin& pin) {
    if (pin.isVertex()) return std::to_string(pin.vertex);
    std::ostringstream out;
    out.precision(17);
    out << "triangle " << pin.triangle << " (" << pin.barycentric[0] << ", " << pin.barycentric[1]
        << ", " << pin.barycentric[2] << ')';
    return out.str();
  }
};

}  // namespace Catch
