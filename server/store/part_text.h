#pragma once
/// The text form of a session's small parts (pins, handles, the weights'
/// report), the same in every medium: compact JSON.
///
///   pins      [i | {"triangle": t, "barycentric": [a, b, c]}, ...]: a vertex
///             pin's vertex, or a point pin's triangle and weights
///   handles   [{"type": "point"|"bone", "vertices": [i, ...],
///               "rest_from": [x, y], "rest_to": [x, y]}, ...]
///   report    {"kkt_residual", "iterations", "converged", "milliseconds"}
///
/// Numbers are written with round-trip precision.

#include <string>
#include <string_view>
#include <vector>

#include "core/mesh/pins.h"
#include "core/skinning/handles.h"
#include "proto/json_text.h"
#include "proto/skinning_codec.h"

namespace deform::server {

std::string encodePinsText(const std::vector<MeshPin>& pins);
/// Not yet checked against a mesh (restoreSession does that).
/// @throws std::exception when it is malformed
std::vector<MeshPin> decodePinsText(std::string_view text);

std::string encodeHandlesText(const std::vector<Handle>& handles);
/// Not yet checked against a mesh (restoreSession does that).
/// @throws std::exception when it is malformed
std::vector<Handle> decodeHandlesText(std::string_view text);

std::string encodeWeightsReportText(const proto::WeightsReport& report);
/// @throws std::exception when it is malformed
proto::WeightsReport decodeWeightsReportText(std::string_view text);

/// The same parts inside a larger document (a session file): the parsed
/// values. The encoders are proto::handlesJson and proto::weightsReportJson.
/// @throws std::exception as the decoders above
std::vector<MeshPin> pinsOf(const proto::Json& value);
proto::Json pinsText(const std::vector<MeshPin>& pins);
std::vector<Handle> handlesOf(const proto::Json& value);
proto::WeightsReport weightsReportOf(const proto::Json& value);

}  // namespace deform::server
