#pragma once
/// Helpers shared by the wire-format unit tests.

#include <catch2/catch.hpp>
#include <string>

#include "proto/errors.h"

namespace deform::test {

/// Runs f, which must throw proto::ApiError; returns it.
template <class F>
proto::ApiError apiErrorOf(F&& f) {
  try {
    f();
  } catch (const proto::ApiError& e) {
    return e;
  }
  FAIL("no ApiError thrown");
  return proto::ApiError(0, "", "");
}

/// The error's field pointer, or "<none>".
inline std::string fieldOf(const proto::ApiError& e) { return e.field.value_or("<none>"); }

}  // namespace deform::test
