#include "proto/json_text.h"

#include <string>
#include <vector>

#include "proto/errors.h"

namespace deform::proto {

std::string escapePointerToken(const std::string& token) {
  std::string escaped;
  for (char c : token) {
    if (c == '~')
      escaped += "~0";
    else if (c == '/')
      escaped += "~1";
    else
      escaped += c;
  }
  return escaped;
}

namespace {

/// nlohmann's id for "number overflow parsing '1e999'".
constexpr int kNumberOverflow = 406;


/// Largest number of elements of one JSON array: the triangles of the
/// largest mesh accepted (ApiLimits::maxTriangles).
constexpr std::size_t kMaxArrayElements = 4'000'000;
/// Largest number of values in one document: the largest mesh's vertex and
/// triangle rows with their numbers (22 million), and some room.
constexpr std::size_t kMaxJsonValues = 32'000'000;

/// Builds the document like nlohmann's own DOM parser, but keeps track of
/// where it is so that a failure can be reported as a JSON pointer.
class LocatingDomBuilder final : public nlohmann::json_sax<Json> {
 public:
  Json root;

  /// Set when parse_error was called.
  bool failed = false;
  int failureId = 0;
  std::string failureMessage;
  /// Pointer of the value being read when parsing failed.
  std::string failurePointer;
  /// Set when the builder itself stopped the parse (a duplicate key, a limit).
  bool stopped = false;
  int stopStatus = 0;
  std::string stopCode, stopMessage, stopPointer;

  bool null() override { return put(nullptr); }
  bool boolean(bool value) override { return put(value); }
  bool number_integer(number_integer_t value) override { return put(value); }
  bool number_unsigned(number_unsigned_t value) override { return put(value); }
  bool number_float(number_float_t value, const string_t&) override { return put(value); }
  bool string(string_t& value) override { return put(std::move(value)); }
  bool binary(binary_t& value) override { return put(Json(value)); }

  bool start_object(std::size_t) override { return open(Json::object()); }
  bool key(string_t& key) override {
    Frame& top = open_.back();
    if (top.container->contains(key)) {
      // nlohmann keeps the last of two equal keys; a body saying two things
      // at once is refused instead.
      top.key = key;
      return stop(400, "invalid_field", "the member \"" + key + "\" appears twice");
    }
    top.key = key;
    return true;
  }
  bool end_object() override { return close(); }
  bool start_array(std::size_t) override { return open(Json::array()); }
  bool end_array() override { return close(); }

  bool parse_error(std::size_t, const std::string&,
                   const nlohmann::detail::exception& error) override {
    failed = true;
    failureId = error.id;
    failureMessage = error.what();
    failurePointer = currentPointer();
    return false;
  }

 private:
  struct Frame {
    Json* container;
    std::string key;  // the current member's key, for objects
  };

  /// Stores a value at the current position; returns where it went.
  /// Pointers into containers stay valid while they are open: nothing is
  /// appended to a parent while one of its children is being filled.
  Json* place(Json value) {
    if (open_.empty()) {
      root = std::move(value);
      return &root;
    }
    Frame& top = open_.back();
    if (top.container->is_array()) {
      top.container->push_back(std::move(value));
      return &top.container->back();
    }
    Json& slot = (*top.container)[top.key];
    slot = std::move(value);
    return &slot;
  }

  bool put(Json value) {
    if (!count()) return false;
    place(std::move(value));
    return true;
  }

  bool open(Json container) {
    if (!count()) return false;
    Json* placed = place(std::move(container));
    open_.push_back({placed, {}});
    return true;
  }

  /// Counts a value against the limits (a DOM costs about 100 bytes per
  /// small array, so a 62 MB body of 11 million vertex rows would take
  /// 2.6 GB): the parse stops once one array or the whole document is over.
  bool count() {
    if (++values_ > kMaxJsonValues)
      return stop(413, "payload_too_large",
                  "the document holds more than " + std::to_string(kMaxJsonValues) + " values");
    if (!open_.empty() && open_.back().container->is_array() &&
        open_.back().container->size() >= kMaxArrayElements)
      return stop(413, "payload_too_large",
                  "an array holds more than " + std::to_string(kMaxArrayElements) + " elements");
    return true;
  }

  bool stop(int status, std::string code, std::string message) {
    stopped = true;
    stopStatus = status;
    stopCode = std::move(code);
    stopMessage = std::move(message);
    stopPointer = currentPointer();
    return false;
  }

  bool close() {
    open_.pop_back();
    return true;
  }

  /// The pointer of the value being read: in each open container the child
  /// being filled (the last element or current key); in the innermost one the
  /// next element.
  std::string currentPointer() const {
    std::string pointer;
    for (std::size_t i = 0; i < open_.size(); ++i) {
      const Frame& frame = open_[i];
      const bool innermost = i + 1 == open_.size();
      if (frame.container->is_array()) {
        const std::size_t size = frame.container->size();
        pointer += "/" + std::to_string(innermost ? size : size - 1);
      } else {
        pointer += "/" + escapePointerToken(frame.key);
      }
    }
    return pointer;
  }

  std::vector<Frame> open_;
  std::size_t values_ = 0;
};

}  // namespace

Json parseJson(std::string_view text) {
  LocatingDomBuilder builder;
  Json::sax_parse(text.begin(), text.end(), &builder);
  if (builder.stopped)
    throw ApiError(builder.stopStatus, builder.stopCode, builder.stopMessage, builder.stopPointer);
  if (!builder.failed) return std::move(builder.root);
  if (builder.failureId == kNumberOverflow)
    throw invalidGeometry(builder.failurePointer,
                          "a number overflows a double (coordinates must be finite)");
  throw ApiError(400, "malformed_json", withoutJsonTag(builder.failureMessage), "");
}

std::string dumpJson(const Json& value) {
  return value.dump(-1, ' ', false, Json::error_handler_t::replace);
}

}  // namespace deform::proto
