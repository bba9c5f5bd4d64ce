#include "tornado/core/error.h"

#include <gtest/gtest.h>

#include <string>

using namespace tornado;

TEST(Check, OperandsAreEvaluatedOnce) {
    int calls = 0;
    auto next = [&] { return ++calls; };
    TORNADO_CHECK_EQ(next(), 1);  // a passing check: one call
    EXPECT_EQ(calls, 1);
    try {
        TORNADO_CHECK_LT(next(), 0);  // a failing one: one call, and the message shows that value
        FAIL() << "expected InternalError";
    } catch (const InternalError& e) {
        EXPECT_EQ(calls, 2);
        EXPECT_NE(std::string(e.what()).find("next() < 0 (2 vs 0)"), std::string::npos) << e.what();
    }
}
