#include "tornado/core/background_writer.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <atomic>
#include <stdexcept>

#include "tornado/core/error.h"

using namespace tornado;

TEST(BackgroundWriter, RunsEveryWriteWithAtMostMaxPendingInFlight) {
    for (int threads : {1, 2}) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
        std::atomic<int> done{0};
        int mostPending = 0;
        BackgroundWriter writer(4);
        for (int i = 1; i <= 50; ++i) {
            writer.submit([&] { ++done; });
            mostPending = std::max(mostPending, i - done.load());  // submitted, not finished
        }
        writer.wait();
        EXPECT_EQ(done, 50) << threads << " threads";
        EXPECT_LE(mostPending, 4) << threads << " threads";
        EXPECT_GE(writer.busySeconds(), 0.0);
    }
}

TEST(BackgroundWriter, AnErrorStopsTheNextSubmitAndWait) {
    BackgroundWriter writer(2);
    writer.submit([] { throw OutputError("disk full writing frame 3"); });
    // The error comes back at the next submit or at wait, once.
    bool thrown = false;
    try {
        for (int i = 0; i < 10; ++i) writer.submit([] {});
        writer.wait();
    } catch (const OutputError& e) {
        thrown = true;
        EXPECT_STREQ(e.what(), "disk full writing frame 3");
    }
    EXPECT_TRUE(thrown);
    EXPECT_NO_THROW(writer.wait());
}
