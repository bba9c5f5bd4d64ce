#include <gtest/gtest.h>

#include "tornado/core/error.h"
#include "tornado/core/frame_range.h"

using namespace tornado;

TEST(FrameRange, AllAndEmptySelectEveryFrame) {
    EXPECT_EQ(parseFrameSpec("all", 4), (std::vector<int>{1, 2, 3, 4}));
    EXPECT_EQ(parseFrameSpec("", 3), (std::vector<int>{1, 2, 3}));
    EXPECT_EQ(parseFrameSpec("all", 1003, "seq", 1001), (std::vector<int>{1001, 1002, 1003}));
}

TEST(FrameRange, RangesStepsListsAndOpenEnds) {
    EXPECT_EQ(parseFrameSpec("2-5", 10), (std::vector<int>{2, 3, 4, 5}));
    EXPECT_EQ(parseFrameSpec("1-9x4", 10), (std::vector<int>{1, 5, 9}));
    EXPECT_EQ(parseFrameSpec("5,7,9", 10), (std::vector<int>{5, 7, 9}));
    EXPECT_EQ(parseFrameSpec("8-", 10), (std::vector<int>{8, 9, 10}));
    EXPECT_EQ(parseFrameSpec("3, 1-2, 3", 10), (std::vector<int>{1, 2, 3}));
}

TEST(FrameRange, MalformedSpecsAreUsageErrors) {
    EXPECT_THROW(parseFrameSpec("a-b", 10), UsageError);
    EXPECT_THROW(parseFrameSpec("5-2", 10), UsageError);
    EXPECT_THROW(parseFrameSpec("1-5x0", 10), UsageError);
    EXPECT_THROW(parseFrameSpec("1,,2", 10), UsageError);
}

TEST(FrameRange, OutsideTheClipNamesTheClipAndItsRange) {
    try {
        parseFrameSpec("1-241", 90, "clip.mp4");
        FAIL() << "expected InputError";
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("241"), std::string::npos) << msg;
        EXPECT_NE(msg.find("clip.mp4"), std::string::npos) << msg;
        EXPECT_NE(msg.find("1-90"), std::string::npos) << msg;
    }
    EXPECT_THROW(parseFrameSpec("0-3", 10), InputError);
}

// Every memory refusal (render, preview, extend, scene budgets) shares one wording, with the
// estimate and the budget in GB.
TEST(Errors, OverBudgetMessageNamesTheEstimateAndTheBudget) {
    EXPECT_EQ(tornado::overBudgetMessage("a 100000x100000 render", 1.2345e11, 4e9, " for its film and caches"),
              "a 100000x100000 render needs about 123.45 GB for its film and caches, over the 4.00 GB budget");
    EXPECT_EQ(tornado::overBudgetMessage("x", 5e9, 2e9, "", "; use less"),
              "x needs about 5.00 GB, over the 2.00 GB budget; use less");
}
