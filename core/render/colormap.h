#pragma once
/// Perceptual colour maps for scalar fields.

#include <array>

namespace deform {

/// The viridis colour map at t (clamped to [0, 1]; 0 is the low end, dark
/// blue-violet, 1 the high end, yellow): sRGB channels in [0, 1], linearly
/// interpolated between the 256 entries of the published table.
std::array<float, 3> viridis(double t);

}  // namespace deform
