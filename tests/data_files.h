#pragma once
/// The files of the project's data/ folder (see data/README.md), for the
/// tests that read them. DEFORM_REPO_DATA is that folder's path, defined by
/// the test target.

#include <catch2/catch.hpp>
#include <fstream>
#include <iterator>
#include <string>

namespace deform::test {

/// The bytes of data/<name>. A missing or empty file fails the running test
/// case: the data is part of the repository, so its absence is a broken
/// checkout, not a reason to skip.
inline std::string dataFile(const std::string& name) {
  const std::string path = std::string(DEFORM_REPO_DATA) + "/" + name;
  std::ifstream in(path, std::ios::binary);
  if (!in) FAIL("cannot read " << path << " (the repository's data/, see data/README.md)");
  std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (bytes.empty()) FAIL(path << " is empty (see data/README.md)");
  return bytes;
}

}  // namespace deform::test
