#pragma once
/// The one error shape of the API and the mapping of every exception to it.
///
/// Every failure travels as
///
///   {"error": {"code": "invalid_field", "message": "...", "field": "/mesh/vertices/2/0"}}
///
/// where `field` is a JSON pointer into the request (RFC 6901): "" for the
/// body as a whole (malformed JSON), "/mesh/triangles/12" for one element.
/// Query parameters are addressed as members ("/iterations"), and a binary
/// vertex block by the member it stands for ("/targets"). `field` is absent
/// when no single input is to blame.
///
/// Codes and statuses:
///   malformed_json          400  the body is not JSON
///   invalid_field           400  a field is missing, of the wrong type or out of range
///   unauthorized            401  the server needs an API key and none or a wrong one came
///   forbidden               403  a browser origin the server does not allow (CORS), or
///                                listing shapes on a server that does not list them
///   not_found               404  unknown session id or path
///   method_not_allowed      405  known path, wrong method
///   pins_not_set            409  deform before pins are set
///   handles_not_set         409  lbs deform or weights before handles are set
///   weights_pending         409  lbs deform or weights while the weights are computed
///   superseded              409  (a job's error) a newer handle set replaced the job's;
///                                another server changed or deleted the shape meanwhile
///   too_many_poses          409  a shape stores the most poses it may
///   too_many_jobs           429  the background job queue is full (Retry-After)
///   payload_too_large       413  body or mesh over the configured limits
///   unsupported_media_type  415  Content-Type the endpoint does not take
///   invalid_geometry        422  valid JSON that is geometrically unusable
///   invalid_image           422  an upload that is not a usable picture (not an
///                                image, truncated, empty, nothing opaque)
///   numerical_failure       422  a solver failed on input that passed validation
///   internal                500  anything unforeseen (a bug, out of memory)
///   storage_unavailable     503  a change could not be written to the server's disk
///   insufficient_storage    507  a change could not be written: the disk is full
///   overloaded              503  the HTTP work queue is full, or the request
///                                waited in it too long (Retry-After)
///   shutting_down           503  the server is stopping (Retry-After); also the
///                                error of a weights job it abandoned

#include <exception>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/base/errors.h"

namespace deform::proto {

/// An error with its HTTP status, code and field pointer.
struct ApiError : std::runtime_error {
  ApiError(int status, std::string code, const std::string& message,
           std::optional<std::string> field = std::nullopt)
      : std::runtime_error(message),
        status(status),
        code(std::move(code)),
        field(std::move(field)) {}

  int status;
  std::string code;
  /// JSON pointer of the offending input ("" is the whole body); none when
  /// no input is to blame.
  std::optional<std::string> field;
};

/// An error of a layer above this one (a session's state, the store) that
/// names its code from the table above but not its status: describeError
/// looks the status up, so that the code-to-status table is written once,
/// here, and domain code says what went wrong, not what HTTP makes of it.
struct CodedError : std::runtime_error {
  CodedError(std::string code, const std::string& message,
             std::optional<std::string> field = std::nullopt)
      : std::runtime_error(message), code(std::move(code)), field(std::move(field)) {}

  std::string code;
  /// As ApiError::field.
  std::optional<std::string> field;
};

/// The status of a code that CodedError may carry; 500 for any other.
int statusOfCode(const std::string& code);

/// 400 invalid_field at `field`.
ApiError invalidField(const std::string& field, const std::string& message);
/// 422 invalid_geometry at `field`.
ApiError invalidGeometry(const std::string& field, const std::string& message);
/// 404 not_found.
ApiError notFound(const std::string& message);

/// Turns a core location ("triangles/12") into a JSON pointer under `prefix`
/// ("/mesh" → "/mesh/triangles/12"). An empty location gives `prefix` itself.
std::string pointerUnder(const std::string& prefix, const std::string& location);

/// Runs `f`; an InvalidInput it throws comes out as 422 invalid_geometry with
/// its location put under `prefix` ("/pins" + "0/point" → "/pins/0/point").
template <class F>
decltype(auto) locatedUnder(const std::string& prefix, F&& f) {
  try {
    return f();
  } catch (const InvalidInput& e) {
    throw invalidGeometry(pointerUnder(prefix, e.location()), e.what());
  }
}

/// nlohmann's exception message without its "[json.exception.parse_error.101] " tag.
std::string withoutJsonTag(const std::string& what);

/// `{"error": {"code", "message", "field"}}`; `field` is omitted when none.
nlohmann::json errorBody(const std::string& code, const std::string& message,
                         const std::optional<std::string>& field = std::nullopt);

/// An error ready to send.
struct ErrorReply {
  int status;
  nlohmann::json body;
};

/// Maps any exception to its reply:
///   ApiError                   → its own status, code and field
///   CodedError                 → statusOfCode(code), its code and field
///   deform::InvalidInput       → 422 invalid_geometry, field "/" + location()
///                                (none when the location is empty)
///   deform::NumericalFailure   → 422 numerical_failure
///   nlohmann::json exceptions  → 400 malformed_json
///   anything else              → 500 internal
ErrorReply describeError(std::exception_ptr error) noexcept;

}  // namespace deform::proto
