// multipart/form-data bodies split into parts, without sockets.
#include "server/multipart.h"

#include <catch2/catch.hpp>

using namespace deform::server;

namespace {

const char* kType = "multipart/form-data; boundary=----Xy12";

std::string part(const std::string& disposition, const std::string& content,
                 const std::string& type = "") {
  std::string text = "------Xy12\r\nContent-Disposition: " + disposition + "\r\n";
  if (!type.empty()) text += "Content-Type: " + type + "\r\n";
  return text + "\r\n" + content + "\r\n";
}

}  // namespace

TEST_CASE("A form's parts come with their names, file names and types, ordered by name",
          "[multipart]") {
  const std::string png("\x89PNG\r\n\x1a\n\r\n--notTheBoundary");
  const std::string body =
      "preamble\r\n" + part("form-data; name=\"density\"", "fine") +
      part("form-data; name=\"image\"; filename=\"a \\\"b\\\".png\"", png, "image/png") +
      part("form-data; name=expand", "") + "------Xy12--\r\nepilogue";
  const std::vector<FormPart> parts = parseMultipart(kType, body);
  REQUIRE(parts.size() == 3);
  CHECK(parts[0].name == "density");
  CHECK(parts[0].content == "fine");
  CHECK(parts[0].filename.empty());
  CHECK(parts[1].name == "expand");
  CHECK(parts[1].content.empty());
  CHECK(parts[2].name == "image");
  CHECK(parts[2].filename == "a \"b\".png");
  CHECK(parts[2].contentType == "image/png");
  CHECK(parts[2].content == png);
}

TEST_CASE("The boundary may be quoted, and the media type in any case", "[multipart]") {
  CHECK(isMultipartFormData("Multipart/Form-Data ; boundary=x"));
  CHECK_FALSE(isMultipartFormData("multipart/mixed; boundary=x"));
  const std::string body = part("form-data; name=\"a\"", "1") + "------Xy12--";
  CHECK(parseMultipart("multipart/form-data; charset=utf-8; boundary=\"----Xy12\"", body).size() ==
        1);
}

TEST_CASE("A malformed form is refused", "[multipart]") {
  const std::string good = part("form-data; name=\"a\"", "1");
  CHECK_THROWS_AS(parseMultipart("multipart/form-data", good + "------Xy12--"), MultipartError);
  CHECK_THROWS_AS(parseMultipart("multipart/form-data; boundary=", good), MultipartError);
  CHECK_THROWS_AS(parseMultipart(kType, "no delimiter at all"), MultipartError);
  CHECK_THROWS_AS(parseMultipart(kType, good), MultipartError);  // no close delimiter
  CHECK_THROWS_AS(parseMultipart(kType, good.substr(0, good.size() - 4)), MultipartError);
  CHECK_THROWS_AS(parseMultipart(kType, part("form-data", "x") + "------Xy12--"), MultipartError);
  CHECK_THROWS_AS(parseMultipart(kType, part("attachment; name=\"a\"", "x") + "------Xy12--"),
                  MultipartError);
  CHECK_THROWS_AS(parseMultipart(kType,
                                 "------Xy12\r\nContent-Disposition: form-data; "
                                 "name=\"a\"\r\nno end of headers"),
                  MultipartError);
  std::string many;
  for (int k = 0; k < 11; ++k) many += good;
  CHECK_THROWS_AS(parseMultipart(kType, many + "------Xy12--", 10), MultipartError);
}
