// End-to-end tests of the tornadovdb executable: flags, exit codes, messages, outputs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "../common/movie_probe.h"
#include "../common/run_tool.h"
#include "../common/scratch_dir.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/image_io.h"
#include "tornado/fit/fit_io.h"
#include "tornado/fit/fitter.h"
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

// Usage errors carry the documented "tornadovdb <command>: error:" prefix; an unknown command is
// named with the list of commands (it used to say "A subcommand is required"); a mistyped flag
// or command gets a "did you mean", as scene keys do.
TEST(CliErrors, NameTheCommandAndSuggestTheClosestNames) {
    const auto check = [](const std::string& args, const std::vector<std::string>& wanted) {
        const RunResult r = run(args);
        EXPECT_EQ(r.code, 2) << args << ": " << r.both;
        for (const std::string& w : wanted) EXPECT_TRUE(contains(r.both, w)) << args << ": wanted '" << w << "' in\n" << r.both;
    };
    const std::string commands = "run, synth, segment, fit, shape, extend, cache, render, preview, compare";
    check("bogus", {"tornadovdb: error: unknown command 'bogus'", commands});
    check("rendr --vdb x.vdb", {"tornadovdb: error: unknown command 'rendr' (did you mean 'render'?)"});
    check("--quiet --threads 2", {"tornadovdb: error: no command given", commands});
    check("render --vdb x.vdb --out y.exr --sppp 3", {"tornadovdb render: error: unknown flag --sppp (did you mean --spp?)",
                                                      "tornadovdb render --help"});
    check("segment clip.mp4 --out o --thresold=0.5", {"tornadovdb segment: error: unknown flag --thresold=0.5 (did you mean --threshold?)"});
    check("--thread 2 cache --fit f.json --out o", {"unknown flag --thread (did you mean --threads?)"});
    check("render --vdb x.vdb --out y.exr --spp abc", {"tornadovdb render: error:", "--spp"});
    check("extend --out x.json --frames 3", {"tornadovdb extend: error:", "fit"});
    // Help and version are not errors.
    EXPECT_EQ(run("render --help").code, 0);
    EXPECT_EQ(run("--version").code, 0);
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

// render.aovs.movie, preview.aovs.movie and compare.movie: each stage's movie of every frame.
// A resumed run that renders some frames again remakes the movie from the frames on disk; a run
// over part of the frames (a farm chunk) leaves it to the run that has them all.
TEST_F(Cli, RunWritesEachStagesMovieAndRemakesItFromTheFramesOnDisk) {
    const fs::path dir = dir_ / "run_movies";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "tiny",
        "footage": {"synthetic": {"width": 200, "height": 150, "frames": 6, "seed": 3}},
        "cache": {"voxel_size_m": 4},
        "camera": {"match_footage": true},
        "render": {"samples": 1, "aovs": {"movie": true}},
        "preview": {"aovs": {"movie": true}},
        "compare": {"frames": "1,6", "movie": true}})";
    const fs::path out = dir / "out";
    RunResult r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    const auto frames = [](const fs::path& movie) {
        const tornado::test::DecodedMovie m = tornado::test::decodeMovie(movie.string());
        return std::to_string(m.frames.size()) + " frames " + std::to_string(m.width) + "x" + std::to_string(m.height);
    };
    for (const char* m : {"render/tornado.mp4", "preview/tornado.mp4"}) {
        EXPECT_EQ(frames(out / m), "6 frames 200x150") << m;
        EXPECT_TRUE(contains(r.out, (out / m).string())) << r.out;
    }
    EXPECT_EQ(frames(out / "compare/preview_vs_render.mp4"), "6 frames 404x150");
    EXPECT_EQ(frames(out / "compare/input_vs_render.mp4"), "6 frames 404x150");
    EXPECT_FALSE(contains(r.both, "frames on disk")) << "one process drew every frame: the movies come from memory";
    // A lost frame is rendered again, and the movie is made again from the frames on disk.
    fs::remove(out / "render/tornado.0003.exr");
    const auto previewMovieTime = fs::last_write_time(out / "preview/tornado.mp4");
    r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.both, "render/tornado.mp4 from 6 frames on disk")) << r.both;
    EXPECT_EQ(frames(out / "render/tornado.mp4"), "6 frames 200x150");
    EXPECT_EQ(fs::last_write_time(out / "preview/tornado.mp4"), previewMovieTime) << "an up-to-date movie is kept";
    // A chunk does not make the movie; the run that has every frame does.
    fs::remove(out / "preview/tornado.mp4");
    fs::remove(out / "preview/tornado.0002.exr");
    r = run("run " + scene + " --out " + out.string() + " --frames 1-3 --only preview");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(fs::exists(out / "preview/tornado.0002.exr"));
    EXPECT_FALSE(fs::exists(out / "preview/tornado.mp4"));
    r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_EQ(frames(out / "preview/tornado.mp4"), "6 frames 200x150");
    // Turned off, the movie goes with the frames made with it.
    r = run("run " + scene + " --out " + out.string() + " --set render.aovs.movie=false --only render");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_FALSE(fs::exists(out / "render/tornado.mp4"));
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

// --warm-optimizer picks the warm-started frames' optimiser: both reach the fit's gates against
// the true silhouettes of the synthetic clip at its default size (tests/fit's
// SyntheticVideoSegmented: median >= 0.98, worst frame >= 0.95), and fit.json records which ran.
TEST(CliFit, WarmOptimizerBlockwiseAndSimplexBothFitTheSyntheticClip) {
    const tornado::test::ScratchDir dir("tornadovdb_cli_warm");
    const fs::path d = dir.path();
    RunResult r = run("--quiet synth --out " + (d / "synth").string() + " --frames 12");
    ASSERT_EQ(r.code, 0) << r.both;
    long long evaluations[2] = {0, 0};
    int k = 0;
    for (const std::string method : {"blockwise", "simplex"}) {
        SCOPED_TRACE(method);
        const fs::path out = d / ("fit_" + method);
        r = run("--quiet fit " + (d / "synth" / "clip.mp4").string() + " --no-images --warm-optimizer " + method +
                " --out " + out.string());
        ASSERT_EQ(r.code, 0) << r.both;
        const auto j = nlohmann::json::parse(std::ifstream(out / "fit.json"));
        EXPECT_EQ(j["options"]["warm_optimizer"], method) << j["options"].dump();
        const tornado::FitSequence seq = tornado::readFitJson((out / "fit.json").string());
        ASSERT_EQ(seq.frames.size(), 12u);
        std::vector<double> ious;
        int warm = 0;
        for (const tornado::FitFrame& f : seq.frames) {
            warm += f.warmStarted ? 1 : 0;
            if (f.warmStarted) evaluations[k] += f.evaluations;
            const tornado::Mask truth =
                tornado::readMask(tornado::framePath((d / "synth" / "truth").string(), "silhouette", f.frame, "png"));
            ious.push_back(tornado::modelIoU(f.params, truth));
        }
        EXPECT_GE(warm, 8);  // the optimiser under test fitted (nearly) every frame after the first
        std::sort(ious.begin(), ious.end());
        std::printf("%s: IoU against the truth median %.4f min %.4f, %d warm-started frames\n", method.c_str(),
                    ious[ious.size() / 2], ious.front(), warm);
        EXPECT_GE(ious[ious.size() / 2], 0.98);
        EXPECT_GE(ious.front(), 0.95);
        ++k;
    }
    EXPECT_NE(evaluations[0], evaluations[1]);  // two optimisers ran, not one under two names
}

TEST_F(Cli, UnknownWarmOptimizerIsAUsageErrorBeforeAnyWork) {
    const fs::path out = dir_ / "badwarm";
    const RunResult r = run("fit " + clip() + " --warm-optimizer nelder-mead --out " + out.string());
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.both, "--warm-optimizer 'nelder-mead' is not one of: blockwise, simplex")) << r.both;
    EXPECT_FALSE(fs::exists(out));
}

TEST_F(Cli, RunFitsWithTheScenesWarmOptimizer) {
    const fs::path dir = dir_ / "runwarm";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "warm",
        "footage": {"synthetic": {"width": 200, "height": 150, "frames": 4, "seed": 3}},
        "fit": {"warm_optimizer": "simplex"},
        "cache": {"enabled": false}, "render": {"enabled": false}, "preview": {"enabled": false}})";
    const fs::path out = dir / "out";
    const RunResult r = run("--quiet run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    const auto fit = nlohmann::json::parse(std::ifstream(out / "fit" / "fit.json"));
    EXPECT_EQ(fit["options"]["warm_optimizer"], "simplex") << fit["options"].dump();
    const auto resolved = nlohmann::json::parse(std::ifstream(out / "scene.resolved.json"));
    EXPECT_EQ(resolved["fit"]["warm_optimizer"], "simplex") << resolved["fit"].dump();
}

namespace {

// With a SCENE, a stage command's own flags (other than --out and --frames) would be ignored:
// they are refused before any work, naming them and the --set that does the job; --set itself
// is validated like the file.
TEST_F(Cli, StageFlagsGivenWithASceneAreRefusedAndSetIsValidated) {
    const fs::path dir = dir_ / "sceneflags";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "flags", "output": ")" + (dir / "out").string() +
                                R"(", "footage": {"synthetic": {"frames": 3}}})";
    const std::pair<std::string, std::string> cases[] = {
        {"render", "--spp"}, {"preview", "--res"}, {"cache", "--voxel-size"}};
    for (const auto& [cmd, flag] : cases) {
        const std::string value = flag == "--res" ? " 64x64" : " 2";
        const RunResult r = run(cmd + " " + scene + " " + flag + value + " --out " + (dir / "out").string());
        EXPECT_EQ(r.code, 2) << cmd << ": " << r.both;
        EXPECT_TRUE(contains(r.both, flag + " does not apply with a scene file")) << r.both;
        EXPECT_TRUE(contains(r.both, "--set PATH=VALUE")) << r.both;
    }
    const RunResult bad = run("render " + scene + " --set render.sampels=2");
    EXPECT_EQ(bad.code, 3) << bad.both;
    EXPECT_TRUE(contains(bad.both, "$.render.sampels: unknown key (did you mean \"samples\"?)")) << bad.both;
    const RunResult run2 = run("run " + scene + " --set render.samples=x2");
    EXPECT_EQ(run2.code, 3) << run2.both;
    EXPECT_TRUE(contains(run2.both, "$.render.samples")) << run2.both;
    EXPECT_FALSE(fs::exists(dir / "out")) << "refused before any work";
}

}  // namespace
