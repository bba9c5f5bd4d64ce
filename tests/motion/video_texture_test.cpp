// Video-texture extension: no visible jumps, repeatable per seed, real loops, usable output.
#include "tornado/motion/video_texture.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include "../shape/synthetic_fit.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"

namespace fs = std::filesystem;

namespace tornado {
namespace {

double maxStepLinf(const FitSequence& s) {
    double best = 0;
    for (size_t i = 0; i + 1 < s.frames.size(); ++i) {
        const auto a = s.frames[i].params.pack(), b = s.frames[i + 1].params.pack();
        for (size_t d = 0; d < a.size(); ++d) best = std::max(best, std::fabs(a[d] - b[d]));
    }
    return best;
}

int runTool(const std::string& args, std::string& out) {
    const std::string cmd = std::string(TORNADOVDB_EXE) + " " + args + " 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    char buf[4096];
    while (size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
    const int status = pclose(p);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

TEST(Extend, NinetyToTwoThousandFramesWithoutAJumpLargerThanTheSource) {
    const FitSequence src = testing::syntheticFit(90);
    const auto t0 = std::chrono::steady_clock::now();
    const ExtendResult r = extendSequence(src, 2000, ExtendOptions{});
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_EQ(r.sequence.frames.size(), size_t(2000));
    const double srcMax = maxParameterStep(src), outMax = maxParameterStep(r.sequence);
    ::testing::Test::RecordProperty("extend_seconds", std::to_string(secs));
    std::printf("extend 90 -> 2000: %.3f s, %d jumps, %d/%d sources, max step %.4f px (source %.4f), "
                "Linf %.4f (source %.4f), %d sweeps\n",
                secs, r.stats.jumps, r.stats.distinctSources, r.stats.usableSources, outMax, srcMax,
                maxStepLinf(r.sequence), maxStepLinf(src), r.stats.sweeps);
    EXPECT_LE(outMax, srcMax * (1 + 1e-9)) << "a jump is visible";
    EXPECT_NEAR(r.stats.sourceMaxStep, srcMax, 1e-12);
    EXPECT_NEAR(r.stats.outputMaxStep, outMax, 1e-12);
    for (size_t i = 0; i < r.sequence.frames.size(); ++i) {
        ASSERT_EQ(r.sequence.frames[i].frame, int(i) + 1);
        ASSERT_TRUE(r.sequence.frames[i].params.valid());
    }
    // Loops happen: many jumps, most of the source is used, no long stall on one frame.
    EXPECT_GT(r.stats.jumps, 2000 / 100);
    EXPECT_GE(r.stats.distinctSources, int(0.7 * 90));
    std::set<int> lateSources;
    for (size_t i = 1000; i < 2000; ++i) lateSources.insert(r.provenance[i].sourceFrame);
    EXPECT_GE(int(lateSources.size()), 45) << "still looping through the clip after 1000 frames";
    int run = 0, longestRun = 0;
    for (size_t i = 1; i < r.provenance.size(); ++i) {
        run = r.provenance[i].sourceFrame == r.provenance[i - 1].sourceFrame ? run + 1 : 0;
        longestRun = std::max(longestRun, run);
    }
    EXPECT_EQ(longestRun, 0) << "a source frame repeated: the motion stalls";
    // The first frames are the source itself.
    EXPECT_EQ(r.sequence.frames[0].params.pack(), src.frames[0].params.pack());
}

TEST(Extend, BlendIsContinuousAcrossEveryJump) {
    const FitSequence src = testing::syntheticFit(90);
    const ExtendResult r = extendSequence(src, 1500, ExtendOptions{});
    int jumps = 0;
    for (size_t i = 1; i < r.provenance.size(); ++i) {
        if (!r.provenance[i].jump) continue;
        ++jumps;
        EXPECT_GT(r.provenance[i].blendWeight, 0.5) << "a jump starts with its whole offset, output " << i + 1;
        // The weight then decays to 0 within a bounded number of frames.
        size_t end = i;
        while (end + 1 < r.provenance.size() && r.provenance[end + 1].blendWeight > 0 && !r.provenance[end + 1].jump)
            ++end;
        if (end + 1 < r.provenance.size() && !r.provenance[end + 1].jump) {
            EXPECT_LE(end - i, size_t(60));
        }
    }
    EXPECT_EQ(jumps, r.stats.jumps);
}

TEST(Extend, SameSeedIsIdenticalAndAnotherSeedDiffers) {
    const FitSequence src = testing::syntheticFit(90);
    ExtendOptions o;
    o.seed = 7;
    const nlohmann::json a = extendToJson(extendSequence(src, 600, o), "src.json");
    const nlohmann::json b = extendToJson(extendSequence(src, 600, o), "src.json");
    o.seed = 8;
    const nlohmann::json c = extendToJson(extendSequence(src, 600, o), "src.json");
    EXPECT_EQ(a.dump(), b.dump());
    EXPECT_NE(a["frames"].dump(), c["frames"].dump());
}

// The default scene's own fit (tests/data/default_fit.json): its cheapest loop is frames 1-32.
// A temperature bisected to the jump rate collapses (sigma ~1e-7 px) onto that one loop: every
// seed would play 1-32 forever and frames 33-48 never appear.
FitSequence defaultSceneFit() { return readFitJson(std::string(TORNADO_TEST_DATA_DIR) + "/default_fit.json"); }

std::vector<int> sourceFrames(const ExtendResult& r) {
    std::vector<int> s;
    for (const ExtendProvenance& p : r.provenance) s.push_back(p.sourceFrame);
    return s;
}

TEST(Extend, SeedsPlayDifferentLoopsOfTheDefaultScenesFit) {
    const FitSequence src = defaultSceneFit();
    ExtendOptions o;
    std::set<std::vector<int>> sequences;
    const uint64_t seeds[] = {1, 2, 3, 7, 99, 12345};
    for (uint64_t seed : seeds) {
        o.seed = seed;
        const ExtendResult r = extendSequence(src, 200, o);
        EXPECT_GT(r.stats.jumps, 2) << "seed " << seed;
        sequences.insert(sourceFrames(r));
    }
    EXPECT_EQ(sequences.size(), std::size(seeds)) << "two seeds played the same sequence";
    // The temperature is the paper's small multiple of the mean distance, not a collapsed one.
    const ExtendResult r = extendSequence(src, 200, ExtendOptions{});
    EXPECT_GT(r.stats.sigma, 1.0) << "sigma " << r.stats.sigma << " px";
    EXPECT_NEAR(r.stats.rowJumpProbability, 1.0 / 30, 1e-6);
    // A shorter mean run jumps more often.
    o.seed = 1;
    o.meanRunFrames = 8;
    const ExtendResult often = extendSequence(src, 2000, o);
    o.meanRunFrames = 30;
    const ExtendResult rarely = extendSequence(src, 2000, o);
    EXPECT_GT(often.stats.jumps, rarely.stats.jumps * 3 / 2);
    EXPECT_NE(sourceFrames(often), sourceFrames(rarely));
}

TEST(Extend, EverySourceFrameIsPlayedAndJumpsSpreadOverManyTransitions) {
    const FitSequence src = defaultSceneFit();
    for (uint64_t seed : {1, 2, 3}) {
        ExtendOptions o;
        o.seed = seed;
        const ExtendResult r = extendSequence(src, 20000, o);
        std::map<int, int> visits;
        std::map<std::pair<int, int>, int> jumps;
        for (const ExtendProvenance& p : r.provenance) {
            ++visits[p.sourceFrame];
            if (p.jump) ++jumps[{p.jumpFrom, p.sourceFrame}];
        }
        // Every source frame is played, and none is starved: at least a tenth of a uniform share.
        ASSERT_EQ(int(visits.size()), r.stats.usableSources) << "seed " << seed;
        for (const auto& [frame, n] : visits) EXPECT_GE(n, 20000 / 48 / 10) << "frame " << frame << ", seed " << seed;
        // The jumps taken (the stationary distribution of transitions) are many, none dominant.
        int most = 0;
        for (const auto& [jump, n] : jumps) most = std::max(most, n);
        EXPECT_GE(jumps.size(), size_t(20)) << "seed " << seed;
        EXPECT_LT(most, r.stats.jumps / 3) << "one transition takes " << most << " of " << r.stats.jumps;
        // About one jump per mean run (the blend holds a few back).
        EXPECT_GT(r.stats.jumps, 20000 / 30 / 2);
        EXPECT_LT(r.stats.jumps, 20000 / 30 * 2);
    }
}

TEST(Extend, FramesWithoutAFunnelAreNeverPlayed) {
    FitSequence src = testing::syntheticFit(90);
    for (int i = 40; i < 46; ++i) src.frames[i].noFunnel = src.frames[i].held = true;
    src.frames[80].held = true;
    const ExtendResult r = extendSequence(src, 1500, ExtendOptions{});
    for (const ExtendProvenance& p : r.provenance) {
        EXPECT_FALSE(p.sourceIndex >= 40 && p.sourceIndex < 46) << "played source frame " << p.sourceFrame;
        EXPECT_NE(p.sourceIndex, 80);
    }
    EXPECT_EQ(r.stats.usableSources, 90 - 7);
    EXPECT_LE(maxParameterStep(r.sequence), maxParameterStep(src) * (1 + 1e-9));
    for (int i = 0; i < 89; ++i) src.frames[i].noFunnel = true;
    EXPECT_THROW(extendSequence(src, 10, ExtendOptions{}), InputError);
    EXPECT_THROW(extendSequence(testing::syntheticFit(20), 0, ExtendOptions{}), UsageError);
}

TEST(Extend, ShortSourcesAndTinyRequestsStillWork) {
    const ExtendResult two = extendSequence(testing::syntheticFit(2), 50, ExtendOptions{});
    EXPECT_EQ(two.sequence.frames.size(), size_t(50));
    const ExtendResult one = extendSequence(testing::syntheticFit(30), 1, ExtendOptions{});
    EXPECT_EQ(one.sequence.frames.size(), size_t(1));
}

TEST(Extend, OutputIsAFitJsonWithProvenance) {
    const fs::path dir = fs::temp_directory_path() / ("tornadovdb_extend_" + std::to_string(getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    const FitSequence src = testing::syntheticFit(90);
    writeFitJson((dir / "fit.json").string(), src);
    std::string out;
    const int code = runTool("--quiet extend " + (dir / "fit.json").string() + " --frames 3000 --seed 3 --out " +
                                 (dir / "long.json").string(), out);
    ASSERT_EQ(code, 0) << out;
    EXPECT_NE(out.find("jumps"), std::string::npos) << out;
    const FitSequence back = readFitJson((dir / "long.json").string());
    ASSERT_EQ(back.frames.size(), size_t(3000));
    EXPECT_EQ(back.frames.back().frame, 3000);
    EXPECT_EQ(back.segments, src.segments);
    EXPECT_EQ(back.imageWidth, src.imageWidth);
    EXPECT_LE(maxParameterStep(back), maxParameterStep(src) * (1 + 1e-6));
    const nlohmann::json j = nlohmann::json::parse(readTextFile((dir / "long.json").string()));
    EXPECT_EQ(j["extend"]["seed"], 3);
    EXPECT_TRUE(j["frames"][10]["extend"].contains("source_frame"));
    EXPECT_TRUE(j["frames"][10]["extend"].contains("blend_weight"));

    out.clear();
    EXPECT_EQ(runTool("extend " + (dir / "fit.json").string() + " --frames 10 --alpha 2 --out x.json", out), 2) << out;
    // --frames takes the count or the range 1-N, as the other stages' --frames does.
    out.clear();
    ASSERT_EQ(runTool("--quiet extend " + (dir / "fit.json").string() + " --frames 1-200 --out " +
                          (dir / "range.json").string(), out), 0) << out;
    EXPECT_EQ(readFitJson((dir / "range.json").string()).frames.size(), size_t(200));
    out.clear();
    EXPECT_EQ(runTool("extend " + (dir / "fit.json").string() + " --frames 5-200 --out x.json", out), 2) << out;
    EXPECT_NE(out.find("tornadovdb extend: error: --frames: found '5-200'"), std::string::npos) << out;
    EXPECT_NE(out.find("1-N"), std::string::npos) << out;
    out.clear();
    EXPECT_EQ(runTool("extend " + (dir / "missing.json").string() + " --frames 10 --out x.json", out), 3) << out;
    out.clear();
    ASSERT_EQ(runTool("--quiet shape " + (dir / "long.json").string() + " --frames 1-3 --format ply --out " +
                          (dir / "mesh").string(), out), 0) << out;
    EXPECT_TRUE(fs::exists(dir / "mesh" / "funnel.0003.ply"));
    EXPECT_FALSE(fs::exists(dir / "mesh" / "funnel.0004.ply"));
    EXPECT_TRUE(fs::exists(dir / "mesh" / "control_points.json"));
    out.clear();
    EXPECT_EQ(runTool("shape " + (dir / "fit.json").string() + " --format stl --out " + (dir / "m2").string(), out), 2);
    fs::remove_all(dir);
}

}  // namespace
}  // namespace tornado
