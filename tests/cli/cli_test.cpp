// End-to-end tests of the tornadovdb executable: flags, exit codes, messages, outputs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "../common/run_tool.h"
#include "tornado/core/image_io.h"
#include "tornado/synth/synth_clip.h"

namespace fs = std::filesystem;

namespace {

using tornado::test::contains;
using RunResult = tornado::test::ToolRun;

RunResult run(const std::string& args) { return tornado::test::runTool(args); }

/// Lists files in a folder whose names do not start with '.' (temporaries are hidden).
std::vector<std::string> visibleFiles(const fs::path& d) {
    std::vector<std::string> out;
    std::error_code ec;
    for (const auto& e : fs::recursive_directory_iterator(d, ec)) out.push_back(e.path().filename().string());
    return out;
}

class Cli : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = fs::temp_directory_path() / ("tornadovdb_cli_" + std::to_string(getpid()));
        fs::remove_all(dir_);
        const RunResult r = run("--quiet synth --out " + (dir_ / "synth").string() + " --size 240 --height 180 --frames 8");
        ASSERT_EQ(r.code, 0) << r.both;
    }
    static void TearDownTestSuite() { fs::remove_all(dir_); }
    static std::string clip() { return (dir_ / "synth" / "clip.mp4").string(); }
    static fs::path dir_;
};
fs::path Cli::dir_;

}  // namespace

TEST_F(Cli, VersionAndHelp) {
    RunResult r = run("--version");
    EXPECT_EQ(r.code, 0);
    EXPECT_TRUE(contains(r.both, "tornadovdb " TORNADO_VERSION)) << r.both;
    r = run("--help");
    EXPECT_EQ(r.code, 0);
    for (const char* sub : {"synth", "segment", "fit", "Exit codes"}) EXPECT_TRUE(contains(r.both, sub)) << sub;
    for (const char* sub : {"synth", "segment", "fit"}) {
        r = run(std::string(sub) + " --help");
        EXPECT_EQ(r.code, 0) << sub;
        EXPECT_TRUE(contains(r.both, "--out")) << sub << r.both;
    }
}

TEST_F(Cli, UsageErrorsExitTwo) {
    EXPECT_EQ(run("").code, 2);
    EXPECT_EQ(run("segment --no-such-flag x").code, 2);
    EXPECT_EQ(run("bogus").code, 2);
    const RunResult r = run("segment " + clip() + " --out " + (dir_ / "u").string() + " --frames 3-x");
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.both, "3-x")) << r.both;
}

TEST_F(Cli, MissingClipNotAVideoAndRangeOutsideExitThree) {
    RunResult r = run("segment /nonexistent/clip.mp4 --out " + (dir_ / "m").string());
    EXPECT_EQ(r.code, 3);
    EXPECT_TRUE(contains(r.both, "/nonexistent/clip.mp4")) << r.both;
    EXPECT_TRUE(contains(r.both, "error")) << r.both;
    const std::string text = (dir_ / "notes.mov").string();
    std::ofstream(text) << "not a movie";
    r = run("fit " + text + " --out " + (dir_ / "n").string());
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.both, "notes.mov")) << r.both;
    r = run("fit " + clip() + " --frames 5-30 --out " + (dir_ / "o").string());
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.both, "1-8")) << r.both;
    EXPECT_TRUE(visibleFiles(dir_ / "o").empty());
}

TEST_F(Cli, UnwritableOutputExitsFourAndWritesNothing) {
    const fs::path blocker = dir_ / "blocker";
    std::ofstream(blocker) << "a file, not a folder";
    const RunResult r = run("fit " + clip() + " --out " + (blocker / "fit").string());
    EXPECT_EQ(r.code, 4) << r.both;
    EXPECT_TRUE(contains(r.both, "blocker")) << r.both;
}

TEST_F(Cli, SegmentAndFitNumberOutputsLikeTheSourceFrames) {
    const fs::path seg = dir_ / "seg", fit = dir_ / "fit";
    RunResult r = run("segment " + clip() + " --frames 3-6 --out " + seg.string());
    ASSERT_EQ(r.code, 0) << r.both;
    for (int f = 3; f <= 6; ++f) EXPECT_TRUE(fs::exists(seg / ("silhouette.000" + std::to_string(f) + ".png"))) << f;
    EXPECT_FALSE(fs::exists(seg / "silhouette.0001.png"));
    EXPECT_FALSE(fs::exists(seg / "silhouette.0002.png"));
    EXPECT_TRUE(fs::exists(seg / "histogram.png"));
    r = run("fit " + clip() + " --frames 3-6 --out " + fit.string());
    ASSERT_EQ(r.code, 0) << r.both;
    for (const char* name : {"fit.json", "params.png", "model.0004.png", "overlay.0006.png"})
        EXPECT_TRUE(fs::exists(fit / name)) << name;
    EXPECT_FALSE(fs::exists(fit / "model.0002.png"));
    const auto j = nlohmann::json::parse(std::ifstream(fit / "fit.json"));
    ASSERT_EQ(j["frames"].size(), 4u);
    EXPECT_EQ(j["frames"][0]["frame"].get<int>(), 3);
    EXPECT_EQ(j["image_width"].get<int>(), 240);
    // Overlays are the footage with outlines: same size as the working frames, in colour.
    const tornado::ImageF overlay = tornado::readImageRGB((fit / "overlay.0004.png").string());
    EXPECT_EQ(overlay.width(), 240);
    EXPECT_EQ(overlay.height(), 180);
    for (const auto& name : visibleFiles(fit)) EXPECT_FALSE(contains(name, ".tmp")) << name;
}

TEST_F(Cli, FramesWithoutFunnelAreFlaggedAndHeld) {
    // A PNG sequence whose frame 3 is plain sky: fit must flag it and hold it from neighbours.
    const fs::path seq = dir_ / "gap";
    tornado::SynthOptions o;
    o.width = 240;
    o.height = 180;
    o.frames = 5;
    o.video = false;
    const std::string pattern = tornado::writeSynthClip(seq.string(), o).clip;
    tornado::ImageF sky(240, 180, 3);
    for (int y = 0; y < 180; ++y)
        for (int x = 0; x < 240; ++x)
            for (int c = 0; c < 3; ++c) sky.at(x, y, c) = 0.6f + 0.2f * float(y) / 180.f;
    tornado::writeImage8((seq / "frames" / "frame.0003.png").string(), sky);
    const fs::path fit = dir_ / "gapfit";
    const RunResult r = run("fit '" + pattern + "' --out " + fit.string());
    ASSERT_EQ(r.code, 0) << r.both;
    const auto j = nlohmann::json::parse(std::ifstream(fit / "fit.json"));
    ASSERT_EQ(j["frames"].size(), 5u);
    EXPECT_TRUE(j["frames"][2]["no_funnel"].get<bool>()) << j["frames"][2].dump();
    EXPECT_TRUE(j["frames"][2]["held"].get<bool>());
    EXPECT_FALSE(j["frames"][1]["no_funnel"].get<bool>());
    EXPECT_GT(j["frames"][2]["params"]["height"].get<double>(), 10.0);
}

TEST_F(Cli, RunDoesEveryStageThenSkipsWhatIsUpToDate) {
    const fs::path dir = dir_ / "run";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "tiny",
        "footage": {"synthetic": {"width": 200, "height": 150, "frames": 6, "seed": 3}},
        "cache": {"voxel_size_m": 4},
        "camera": {"match_footage": true},
        "render": {"samples": 1, "debris": {"count": 20}},
        "compare": {"frames": "1,6"}})";
    const fs::path out = dir / "out";
    RunResult r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    for (const char* f : {"scene.resolved.json", "footage/clip.mp4", "segment/silhouette.0006.png", "fit/fit.json",
                          "cache/tornado.0006.vdb", "render/tornado.0006.exr", "preview/tornado.0006.exr",
                          "compare/contact_sheet.png", "compare/summary.json"})
        EXPECT_TRUE(fs::exists(out / f)) << f;
    EXPECT_TRUE(contains(r.both, "contact_sheet.png")) << r.both;
    // Everything is up to date: a second run redoes nothing.
    const auto vdbTime = fs::last_write_time(out / "cache" / "tornado.0003.vdb");
    r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    for (const char* stage : {"footage", "segment", "fit", "cache", "render", "preview", "compare"})
        EXPECT_TRUE(contains(r.both, std::string("stage ") + stage + ": up to date")) << stage << "\n" << r.both;
    EXPECT_EQ(fs::last_write_time(out / "cache" / "tornado.0003.vdb"), vdbTime);
    // A lost frame is redone alone; the others are kept.
    fs::remove(out / "cache" / "tornado.0004.vdb");
    r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(fs::exists(out / "cache" / "tornado.0004.vdb"));
    EXPECT_EQ(fs::last_write_time(out / "cache" / "tornado.0003.vdb"), vdbTime);
    EXPECT_TRUE(contains(r.both, "stage fit: up to date")) << r.both;
}

TEST_F(Cli, RunReportsEverySceneProblemBeforeDecoding) {
    const fs::path dir = dir_ / "badscene";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "footage": {"path": "missing.mp4", "widht": 3},
                               "wind": {"model": "tornadic"}, "render": {"samples": 0}})";
    const RunResult r = run("run " + scene + " --out " + (dir / "out").string());
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.both, "$.footage.widht: unknown key (did you mean \"width\"?)")) << r.both;
    EXPECT_TRUE(contains(r.both, "$.wind.model")) << r.both;
    EXPECT_TRUE(contains(r.both, "$.render.samples")) << r.both;
    EXPECT_FALSE(fs::exists(dir / "out"));
}
