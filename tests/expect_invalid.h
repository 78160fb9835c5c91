#pragma once
// Asserts that a call throws std::invalid_argument whose message contains a
// given piece (error messages are part of the contract: they name the field).
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

namespace grasp::testing {

template <typename Fn>
void ExpectInvalid(Fn&& fn, const std::string& needle) {
  try {
    fn();
    ADD_FAILURE() << "no exception; expected one mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
        << "message: " << e.what() << "\nexpected to contain: " << needle;
  }
}

}  // namespace grasp::testing
