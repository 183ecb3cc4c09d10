// Checking a refusal: the call must throw gss::InputError, and its message must hold every piece given
// (the file, the field, the value at fault).
#pragma once
#include <catch2/catch.hpp>

#include <functional>
#include <string>
#include <vector>

#include "gsscale/errors.h"

namespace gss::test {

inline void require_input_error(const std::function<void()>& f, const std::vector<std::string>& needles) {
  try {
    f();
    FAIL("expected gss::InputError mentioning " << needles.front());
  } catch (const gss::InputError& e) {
    INFO("message: " << e.what());
    for (const auto& n : needles) CHECK(std::string(e.what()).find(n) != std::string::npos);
  }
}

}  // namespace gss::test
