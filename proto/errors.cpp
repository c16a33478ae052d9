#include "proto/errors.h"

#include <map>
#include <new>

#include "core/base/errors.h"

namespace deform::proto {

int statusOfCode(const std::string& code) {
  static const std::map<std::string, int> statuses = {
      {"pins_not_set", 409},        {"handles_not_set", 409},
      {"weights_pending", 409},     {"superseded", 409},
      {"too_many_poses", 409},      {"storage_unavailable", 503},
      {"insufficient_storage", 507},
  };
  const auto it = statuses.find(code);
  return it == statuses.end() ? 500 : it->second;
}

ApiError invalidField(const std::string& field, const std::string& message) {
  return ApiError(400, "invalid_field", message, field);
}

ApiError invalidGeometry(const std::string& field, const std::string& message) {
  return ApiError(422, "invalid_geometry", message, field);
}

ApiError notFound(const std::string& message) { return ApiError(404, "not_found", message); }

std::string pointerUnder(const std::string& prefix, const std::string& location) {
  if (location.empty()) return prefix;
  return prefix + "/" + location;
}

nlohmann::json errorBody(const std::string& code, const std::string& message,
                         const std::optional<std::string>& field) {
  nlohmann::json error = {{"code", code}, {"message", message}};
  if (field) error["field"] = *field;
  return {{"error", std::move(error)}};
}

std::string withoutJsonTag(const std::string& what) {
  if (!what.empty() && what.front() == '[') {
    const auto end = what.find("] ");
    if (end != std::string::npos) return what.substr(end + 2);
  }
  return what;
}

ErrorReply describeError(std::exception_ptr error) noexcept {
  try {
    try {
      std::rethrow_exception(error);
    } catch (const ApiError& e) {
      return {e.status, errorBody(e.code, e.what(), e.field)};
    } catch (const CodedError& e) {
      return {statusOfCode(e.code), errorBody(e.code, e.what(), e.field)};
    } catch (const InvalidInput& e) {
      std::optional<std::string> field;
      if (!e.location().empty()) field = pointerUnder("", e.location());
      return {422, errorBody("invalid_geometry", e.what(), field)};
    } catch (const NumericalFailure& e) {
      return {422, errorBody("numerical_failure", e.what())};
    } catch (const nlohmann::json::exception& e) {
      return {400, errorBody("malformed_json", withoutJsonTag(e.what()), "")};
    } catch (const std::bad_alloc&) {
      return {500, errorBody("internal", "out of memory")};
    } catch (const std::exception& e) {
      return {500, errorBody("internal", std::string("internal error: ") + e.what())};
    } catch (...) {
      return {500, errorBody("internal", "internal error")};
    }
  } catch (...) {
    // Building the body itself failed (out of memory): a body-less 500 is all
    // that is left.
    return {500, nlohmann::json()};
  }
}

}  // namespace deform::proto
