// End-to-end tests of the tornadovdb executable: flags, exit codes, messages, outputs.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <tuple>

#include <OpenImageIO/imageio.h>
#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>

#include "../common/movie_probe.h"
#include "../common/run_tool.h"
#include "../common/scratch_dir.h"
#include "../shape/synthetic_fit.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/color.h"
#include "tornado/core/image_io.h"
#include "tornado/footage/footage.h"
#include "tornado/fit/fit_io.h"
#include "tornado/fit/fitter.h"
#include "tornado/look/plate_analysis.h"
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

// Every command's --help ends with the one exit-code line, the interruptions (130, 143) and the busy
// folder (6) among them.
TEST(CliHelp, EveryCommandsHelpEndsWithTheExitCodes) {
    for (const char* cmd : {"", "run ", "init ", "synth ", "segment ", "fit ", "shape ", "extend ", "plate ", "cache ",
                            "render ", "preview ", "compare ", "export ", "keys "}) {
        const RunResult r = run(std::string(cmd) + "--help");
        EXPECT_EQ(r.code, 0) << cmd;
        EXPECT_TRUE(contains(r.out, "Exit codes: 0 success, 2 usage, 3 bad input, 4 output not writable, 5 "
                                    "refused (budget), 6 another run holds the output folder (run --no-wait), 70 "
                                    "internal error, 130/143 interrupted (SIGINT/SIGTERM"))
            << cmd << "--help:\n" << r.out;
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
// named with the list of commands (not CLI11's bare "A subcommand is required"); a mistyped flag
// or command gets a "did you mean", as scene keys do.
TEST(CliErrors, NameTheCommandAndSuggestTheClosestNames) {
    const auto check = [](const std::string& args, const std::vector<std::string>& wanted) {
        const RunResult r = run(args);
        EXPECT_EQ(r.code, 2) << args << ": " << r.both;
        for (const std::string& w : wanted) EXPECT_TRUE(contains(r.both, w)) << args << ": wanted '" << w << "' in\n" << r.both;
    };
    const std::string commands =
        "run, init, synth, segment, fit, shape, extend, plate, cache, render, preview, compare, export, keys";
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
    // Default pictures: the overlay movie and the parameter plot; per-frame PNGs on request.
    for (const char* name : {"fit.json", "params.png", "overlay.mp4", "silhouettes/silhouette.0003.png", "silhouettes/look.json"})
        EXPECT_TRUE(fs::exists(fit / name)) << name;
    EXPECT_EQ(tornado::plateLookFromJson(nlohmann::json::parse(std::ifstream(fit / "silhouettes" / "look.json"))).frames,
              (std::vector<int>{3, 4, 5, 6}));
    EXPECT_FALSE(fs::exists(fit / "model.0004.png"));
    EXPECT_FALSE(fs::exists(fit / "overlay.0004.png"));
    const auto j = nlohmann::json::parse(std::ifstream(fit / "fit.json"));
    ASSERT_EQ(j["frames"].size(), 4u);
    EXPECT_EQ(j["frames"][0]["frame"].get<int>(), 3);
    EXPECT_EQ(j["image_width"].get<int>(), 240);
    for (const auto& name : visibleFiles(fit)) EXPECT_FALSE(contains(name, ".tmp")) << name;
    const fs::path pngs = dir_ / "fitpngs";
    r = run("fit " + clip() + " --frames 3-6 --pngs --no-movie --out " + pngs.string());
    ASSERT_EQ(r.code, 0) << r.both;
    for (const char* name : {"fit.json", "params.png", "model.0004.png", "overlay.0006.png"})
        EXPECT_TRUE(fs::exists(pngs / name)) << name;
    EXPECT_FALSE(fs::exists(pngs / "model.0002.png"));
    EXPECT_FALSE(fs::exists(pngs / "overlay.mp4"));
    const auto j2 = nlohmann::json::parse(std::ifstream(pngs / "fit.json"));
    for (size_t i = 0; i < 4; ++i) EXPECT_EQ(j2["frames"][i]["params"], j["frames"][i]["params"]) << i;
    // The movie holds the same overlays, in frame order: the footage with outlines, working size.
    const tornado::test::DecodedMovie movie = tornado::test::decodeMovie((fit / "overlay.mp4").string());
    ASSERT_EQ(movie.frames.size(), 4u);
    EXPECT_EQ(movie.width, 240);
    EXPECT_EQ(movie.height, 180);
    // H.264's 4:2:0 chroma blurs the one-pixel outlines (about 28 dB): each movie frame must be
    // that close to its own overlay, and closer to it than to any other frame's.
    std::vector<tornado::Image<uint8_t>> overlays;
    for (int f = 3; f <= 6; ++f) {
        const tornado::ImageF png = tornado::readImageRGB((pngs / ("overlay.000" + std::to_string(f) + ".png")).string());
        ASSERT_EQ(png.width(), 240);
        ASSERT_EQ(png.height(), 180);
        overlays.push_back(tornado::toBytes(png));
    }
    for (size_t i = 0; i < overlays.size(); ++i) {
        const size_t n = overlays[i].data().size();
        const double own = tornado::test::psnr8(overlays[i].data().data(), movie.frames[i].data(), n);
        EXPECT_GT(own, 25.0) << "movie frame " << i;
        for (size_t k = 0; k < overlays.size(); ++k) {
            if (k == i) continue;
            EXPECT_GT(own, tornado::test::psnr8(overlays[k].data().data(), movie.frames[i].data(), n))
                << "movie frame " << i << " looks more like overlay " << k + 3;
        }
    }
    const fs::path bare = dir_ / "fitbare";
    r = run("fit " + clip() + " --frames 3-4 --no-images --out " + bare.string());
    ASSERT_EQ(r.code, 0) << r.both;
    std::vector<std::string> top;
    for (const auto& e : fs::directory_iterator(bare)) top.push_back(e.path().filename().string());
    std::sort(top.begin(), top.end());
    EXPECT_EQ(top, (std::vector<std::string>{"fit.json", "silhouettes"}));
}

// One decoding pass with frames segmented, fitted and drawn while the next ones decode and the
// PNGs are written on worker threads: the same files whatever the thread count.
TEST_F(Cli, FitOutputsDoNotDependOnTheThreadCount) {
    const fs::path one = dir_ / "t1", two = dir_ / "t2";
    RunResult r = run("--threads 1 fit " + clip() + " --pngs --no-movie --out " + one.string());
    ASSERT_EQ(r.code, 0) << r.both;
    r = run("--threads 2 fit " + clip() + " --pngs --no-movie --out " + two.string());
    ASSERT_EQ(r.code, 0) << r.both;
    auto bytes = [](const fs::path& p) {
        std::ifstream in(p, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    size_t compared = 0;
    for (const auto& e : fs::recursive_directory_iterator(one)) {
        if (!e.is_regular_file() || e.path().extension() != ".png") continue;
        const fs::path other = two / fs::relative(e.path(), one);
        EXPECT_EQ(bytes(e.path()), bytes(other)) << other;
        ++compared;
    }
    // silhouette, model, overlay per frame; histogram, params, the static-overlay mask
    EXPECT_EQ(compared, 8u * 3 + 1 + 1 + 1);
    auto frames = [](const fs::path& dir) {
        nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "fit.json"));
        for (auto& f : j["frames"]) f.erase("seconds");  // wall time, the one varying field
        return j["frames"];
    };
    EXPECT_EQ(frames(one), frames(two));
}

// The overlay movie's encoder dies while frames are still coming: fit stops with exit 4 and
// ffmpeg's message, and leaves no movie and no temporary.
TEST_F(Cli, FitWhoseMovieEncoderDiesExitsFourAndLeavesNoMovie) {
    const fs::path dir = dir_ / "deadenc";
    fs::create_directories(dir);
    const fs::path fake = dir / "fake_ffmpeg.sh";
    std::ofstream(fake) << "#!/bin/sh\nhead -c 300000 > /dev/null\necho 'encoder gave up' >&2\nexit 1\n";
    fs::permissions(fake, fs::perms::owner_all);
    setenv("TORNADO_FFMPEG", fake.c_str(), 1);
    const RunResult r = run("fit " + clip() + " --pngs --out " + (dir / "out").string());
    unsetenv("TORNADO_FFMPEG");
    EXPECT_EQ(r.code, 4) << r.both;
    EXPECT_TRUE(contains(r.both, "overlay.mp4")) << r.both;
    EXPECT_TRUE(contains(r.both, "encoder gave up")) << r.both;
    EXPECT_FALSE(fs::exists(dir / "out" / "overlay.mp4"));
    for (const auto& e : fs::recursive_directory_iterator(dir / "out"))
        EXPECT_FALSE(contains(e.path().filename().string(), ".tmp")) << e.path();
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
    for (const char* f : {"scene.resolved.json", "footage/clip.mp4", "segment/silhouette.0006.png", "segment/look.json", "fit/fit.json",
                          "cache/tornado.0006.vdb", "render/tornado.0006.exr", "preview/tornado.0006.exr",
                          "compare/contact_sheet.png", "compare/summary.json"})
        EXPECT_TRUE(fs::exists(out / f)) << f;
    EXPECT_TRUE(contains(r.both, "contact_sheet.png")) << r.both;
    // The look from the same pass as the silhouettes (logged with the stage's times), and the
    // matched view's sky from it.
    EXPECT_TRUE(contains(r.both, ", look ")) << r.both;
    EXPECT_TRUE(contains(r.both, "sky from the plate")) << r.both;
    EXPECT_EQ(tornado::plateLookFromJson(nlohmann::json::parse(std::ifstream(out / "segment" / "look.json"))).frames,
              (std::vector<int>{1, 2, 3, 4, 5, 6}));
    // With the matched view the cache carries the footage's colour: Cd (vec3s) in the funnel's and
    // the deck's files; over the funnel's dense voxels its mean is the clip's true funnel colour
    // (truth.json, linear) within what the plate's grain and edges leave, nearer it than the ground's.
    {
        openvdb::initialize();
        const auto truth = nlohmann::json::parse(std::ifstream(out / "footage" / "truth.json"))["colours"];
        for (const char* file : {"tornado.0001.vdb", "deck.0001.vdb"}) {
            openvdb::io::File f((out / "cache" / file).string());
            f.open();
            ASSERT_TRUE(f.hasGrid("Cd")) << file;
            const auto cd = openvdb::gridPtrCast<openvdb::Vec3SGrid>(f.readGrid("Cd"));
            ASSERT_TRUE(cd) << file << ": Cd is not vec3s";
            if (std::string(file) == "tornado.0001.vdb") {
                const auto density = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid("density"));
                ASSERT_TRUE(density);
                const auto acc = cd->getConstAccessor();
                double sum[3] = {0, 0, 0}, n = 0;
                for (auto it = density->cbeginValueOn(); it; ++it) {
                    if (*it < 0.5f) continue;
                    const openvdb::Vec3d w = density->indexToWorld(it.getCoord());
                    const openvdb::Vec3s c = acc.getValue(openvdb::Coord::round(cd->worldToIndex(w)));
                    for (int a = 0; a < 3; ++a) sum[a] += c[a];
                    ++n;
                }
                ASSERT_GT(n, 100);
                double dFunnel = 0, dGround = 0;
                for (int a = 0; a < 3; ++a) {
                    const double m = sum[a] / n, tf = truth["funnel"]["linear"][a].get<double>(),
                                 tg = truth["ground"]["linear"][a].get<double>();
                    std::printf("Cd channel %d: mean %.4f, funnel %.4f, ground %.4f\n", a, m, tf, tg);
                    EXPECT_NEAR(m, tf, 0.015) << "channel " << a;
                    dFunnel += (m - tf) * (m - tf);
                    dGround += (m - tg) * (m - tg);
                }
                EXPECT_LT(dFunnel, dGround);
            }
            f.close();
        }
    }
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

/// Every file under `dir` (hidden ones too) with its inode and modification time: a file written
/// again (under a temporary name, then renamed) changes both.
std::map<std::string, std::pair<ino_t, long long>> fileIdentities(const fs::path& dir) {
    std::map<std::string, std::pair<ino_t, long long>> out;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
        struct stat st {};
        if (!e.is_regular_file() || stat(e.path().c_str(), &st) != 0) continue;
        out[fs::relative(e.path(), dir).string()] = {st.st_ino,
                                                     (long long)st.st_mtim.tv_sec * 1000000000LL + st.st_mtim.tv_nsec};
    }
    return out;
}

/// The files of `before` that `after` lacks or holds another version of, and the new ones.
std::set<std::string> changedFiles(const std::map<std::string, std::pair<ino_t, long long>>& before,
                                   const std::map<std::string, std::pair<ino_t, long long>>& after) {
    std::set<std::string> out;
    for (const auto& [name, id] : before)
        if (!after.count(name) || after.at(name) != id) out.insert(name);
    for (const auto& [name, id] : after)
        if (!before.count(name)) out.insert(name);
    return out;
}

std::string listed(const std::set<std::string>& names) {
    std::string s;
    for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
    return s;
}

// --force with --frames and --only redoes exactly those frames of those stages: the analysis
// stages, the other stages and the other frames are left as they were (a farm re-rendering a few
// frames must not lose the rest). The stage's movie is encoded again from the frames on disk.
TEST_F(Cli, RunForceWithFramesAndOnlyRedoesExactlyThoseFramesOfThoseStages) {
    const fs::path dir = dir_ / "run_force";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "tiny",
        "footage": {"synthetic": {"width": 200, "height": 150, "frames": 4, "seed": 3}},
        "cache": {"voxel_size_m": 4},
        "camera": {"match_footage": true},
        "render": {"samples": 1, "aovs": {"movie": true}},
        "compare": {"frames": "1,4"}})";
    const fs::path out = dir / "out";
    RunResult r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    auto before = fileIdentities(out);
    ASSERT_TRUE(before.count("render/tornado.mp4")) << r.both;

    r = run("run " + scene + " --out " + out.string() + " --frames 1-2 --only render --force");
    ASSERT_EQ(r.code, 0) << r.both;
    auto after = fileIdentities(out);
    EXPECT_EQ(listed(changedFiles(before, after)),
              listed({"render/tornado.0001.exr", "render/tornado.0002.exr", "render/tornado.mp4"}));
    for (const char* stage : {"footage", "segment", "fit", "cache"})
        EXPECT_TRUE(contains(r.both, std::string("stage ") + stage + ": up to date")) << stage << "\n" << r.both;
    EXPECT_TRUE(contains(r.both, "stage render: done")) << r.both;
    EXPECT_TRUE(contains(r.both, "render/tornado.mp4 from 4 frames on disk")) << r.both;
    EXPECT_EQ(tornado::test::decodeMovie((out / "render/tornado.mp4").string()).frames.size(), 4u);

    // One frame of the cache alone: the render made from it is not asked for and is kept.
    before = after;
    r = run("run " + scene + " --out " + out.string() + " --frames 3 --only cache --force");
    ASSERT_EQ(r.code, 0) << r.both;
    after = fileIdentities(out);
    EXPECT_EQ(listed(changedFiles(before, after)), listed({"cache/deck.0003.vdb", "cache/dust.0003.vdb", "cache/tornado.0003.vdb"}));

    // --force alone still redoes everything.
    before = after;
    r = run("--quiet run " + scene + " --out " + out.string() + " --force");
    ASSERT_EQ(r.code, 0) << r.both;
    after = fileIdentities(out);
    for (const char* f : {"footage/clip.mp4", "fit/fit.json", "cache/tornado.0004.vdb", "render/tornado.0004.exr",
                          "preview/tornado.0004.exr", "compare/summary.json"})
        EXPECT_TRUE(changedFiles(before, after).count(f)) << f;
}

// The 3D stages make the frames of one shot: --list-frames lists that shot's frames once the fit
// has run (before it, the footage's, with a warning saying so), and --frames outside the shot is
// refused naming the shot, its frames and the --shot that takes the frame asked for (it used to
// list every frame of the clip and refuse with "fit.json has frames 5-8").
TEST_F(Cli, RunListsTheChosenShotsFramesAndNamesTheShotOfFramesOutsideIt) {
    const fs::path dir = dir_ / "run_shots";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "cuts",
        "footage": {"synthetic": {"width": 200, "height": 150, "frames": 10, "seed": 3, "cut_every": 4}},
        "cache": {"voxel_size_m": 4},
        "render": {"samples": 1}})";
    const std::string base = "run " + scene + " --out " + (dir / "out").string();
    RunResult r = run(base + " --shot 2 --list-frames");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_EQ(r.out, "1\n2\n3\n4\n5\n6\n7\n8\n9\n10\n");
    EXPECT_TRUE(contains(r.err, "are found by the fit, which has not run")) << r.err;
    EXPECT_TRUE(contains(r.err, "run --prepare first")) << r.err;
    r = run("--quiet " + base + " --shot 2 --prepare");
    ASSERT_EQ(r.code, 0) << r.both;
    r = run(base + " --shot 2 --list-frames");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_EQ(r.out, "5\n6\n7\n8\n");
    EXPECT_FALSE(contains(r.err, "has not run")) << r.err;
    r = run(base + " --shot 2 --list-frames --frames 6-");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_EQ(r.out, "6\n7\n8\n");
    for (const std::string flags : {" --shot 2 --frames 2-3 --only cache", " --shot 2 --frames 2-3 --list-frames"}) {
        r = run(base + flags);
        EXPECT_EQ(r.code, 3) << flags << "\n" << r.both;
        EXPECT_TRUE(contains(r.err,
                             "--frames 2-3: frames 2-3 are not in shot 2 (frames 5-8), the shot the 3D stages use "
                             "(shape.shot \"2\")"))
            << r.err;
        EXPECT_TRUE(contains(r.err, "shot 1: frames 1-4")) << r.err;
        EXPECT_TRUE(contains(r.err, "take its shot with --shot 1")) << r.err;
        EXPECT_TRUE(contains(r.err, "else give frames within 5-8")) << r.err;
    }
    EXPECT_FALSE(fs::exists(dir / "out" / "cache" / "tornado.0002.vdb"));
}

// Under the matched view the render and the preview are the footage's size and view: a key the
// view overrides says so (naming the key, its value and the value used) and changing it redoes
// nothing (it used to re-render at the same size, silently). A budget is no setting of the
// outputs either.
TEST_F(Cli, RunUnderTheMatchedViewNamesTheKeysItOverridesAndKeepsTheOutputs) {
    const fs::path dir = dir_ / "run_matched_keys";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "tiny",
        "footage": {"synthetic": {"width": 200, "height": 150, "frames": 3, "seed": 3}},
        "cache": {"voxel_size_m": 4},
        "camera": {"match_footage": true},
        "render": {"samples": 1},
        "compare": {"frames": "1,3"}})";
    const fs::path out = dir / "out";
    RunResult r = run("run " + scene + " --out " + out.string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_FALSE(contains(r.err, "overrides")) << r.err;
    const auto before = fileIdentities(out);
    r = run("run " + scene + " --out " + out.string() +
            " --set render.width=320 --set render.height=180 --set camera.fov_deg=30 --set cache.disk_budget_gb=7");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err,
                         "warning: the matched view (camera.match_footage) renders and previews at the fit's image "
                         "size, 200x150, through the footage's camera, so it overrides render.width=320 (uses 200), "
                         "render.height=180 (uses 150), camera.fov_deg=30.0 (uses "))
        << r.err;
    for (const char* stage : {"cache", "render", "preview", "compare"})
        EXPECT_TRUE(contains(r.both, std::string("stage ") + stage + ": up to date")) << stage << "\n" << r.both;
    EXPECT_EQ(listed(changedFiles(before, fileIdentities(out))), "scene.resolved.json");
    EXPECT_EQ(tornado::readImageRGB((out / "render" / "tornado.0001.exr").string()).width(), 200);
}

// The cache's disk: each run logs the estimate of its largest frame (its voxels measured on a
// sample of its leaves) and of the run; past cache.disk_budget_gb a warning names the keys. The
// matched camera's horizon far from the footage's and tiny silhouettes are said too.
TEST_F(Cli, RunEstimatesTheCachesDiskAndWarnsOfBudgetsHorizonsAndTinySilhouettes) {
    const fs::path dir = dir_ / "run_disk";
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "tiny",
        "footage": {"synthetic": {"width": 200, "height": 150, "frames": 3, "seed": 3}},
        "cache": {"voxel_size_m": 4, "disk_budget_gb": 0.005},
        "camera": {"match_footage": true},
        "render": {"enabled": false}, "preview": {"enabled": false}})";
    const fs::path out = dir / "out";
    RunResult r = run("run " + scene + " --out " + out.string() + " --only cache");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err, "cache: the largest frame ")) << r.err;
    EXPECT_TRUE(contains(r.err, "warning: cache: the run's 3 cache frames would take about ")) << r.err;
    EXPECT_TRUE(contains(r.err, "over cache.disk_budget_gb = 5.0 MB: a larger cache.voxel_size_m (now 4 m")) << r.err;
    EXPECT_FALSE(contains(r.err, "horizon is at row")) << "the synthetic clip's view is its own\n" << r.err;
    EXPECT_FALSE(contains(r.err, "silhouette is tiny")) << r.err;
    // The estimate is near what was written: the files of the largest frame against its estimate.
    const std::string line = r.err.substr(r.err.find("cache: the largest frame "));
    const int frame = std::stoi(line.substr(std::string("cache: the largest frame ").size()));
    const size_t mb = line.find(" MB on disk");
    ASSERT_NE(mb, std::string::npos) << line;
    const double estimate = std::stod(line.substr(line.rfind(' ', mb - 1) + 1)) * 1e6;
    char name[32];
    std::snprintf(name, sizeof name, "%04d.vdb", frame);
    const double actual = double(fs::file_size(out / "cache" / (std::string("tornado.") + name)) +
                                 fs::file_size(out / "cache" / (std::string("deck.") + name)));
    std::printf("frame %d: estimated %.2f MB on disk, written %.2f MB\n", frame, estimate / 1e6, actual / 1e6);
    EXPECT_GT(estimate, 0.7 * actual);
    EXPECT_LT(estimate, 1.6 * actual);

    // The camera far above the one that filmed it: its horizon is far from the footage's.
    r = run("run " + scene + " --out " + out.string() + " --only cache --set camera.match_height_m=300");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err, "warning: matched camera: its horizon is at row ")) << r.err;
    EXPECT_TRUE(contains(r.err, "camera.match_height_m (300)")) << r.err;

    // A frame whose silhouette is a blob against its shot's others.
    nlohmann::json report = nlohmann::json::parse(std::ifstream(out / "segment" / "segment_report.json"));
    report["frames"][1]["area"] = report["frames"][1]["area"].get<double>() / 10;
    std::ofstream(out / "segment" / "segment_report.json") << report.dump(1);
    r = run("run " + scene + " --out " + out.string() + " --only cache --frames 2");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err, "warning: frame 2's silhouette is tiny: ")) << r.err;
    EXPECT_TRUE(contains(r.err, "over shot 1 (frames 1-3), which the 3D stages use")) << r.err;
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
    // Each names the scene key of its flag, with the value given (issue 28: `cache SCENE
    // --voxel-size 2` suggested --set render.samples=64); a flag with no scene key, the form.
    const std::tuple<std::string, std::string, std::string> cases[] = {
        {"render", "--spp", "--set render.samples=2"},
        {"preview", "--res", "--set PATH=VALUE"},
        {"cache", "--voxel-size", "--set cache.voxel_size_m=2"}};
    for (const auto& [cmd, flag, instead] : cases) {
        const std::string value = flag == "--res" ? " 64x64" : " 2";
        const RunResult r = run(cmd + " " + scene + " " + flag + value + " --out " + (dir / "out").string());
        EXPECT_EQ(r.code, 2) << cmd << ": " << r.both;
        EXPECT_TRUE(contains(r.both, flag + " does not apply with a scene file")) << r.both;
        EXPECT_TRUE(contains(r.both, instead)) << r.both;
        EXPECT_FALSE(contains(r.both, "render.samples=64")) << r.both;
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

// Issue 13, item 4: `run CLIP` starts from footage alone — the real clip's settings, the matched
// view, the outputs in ./<clip name>_tornado, the scene printed and written there as scene.json,
// which runs again as it is (every stage then up to date).
TEST_F(Cli, RunOnAClipWritesItsSceneAndRunsEveryStage) {
    const fs::path work = dir_ / "own_clip";
    fs::create_directories(work);
    RunResult r = run("--quiet synth --out " + (work / "made").string() + " --size 160 --height 120 --frames 6");
    ASSERT_EQ(r.code, 0) << r.both;
    fs::rename(work / "made" / "clip.mp4", work / "storm.mp4");
    const fs::path before = fs::current_path();
    fs::current_path(work);  // the output folder is named in the current directory
    r = run("run storm.mp4 --frames 1");
    const RunResult again = run("run storm_tornado/scene.json --frames 1");
    fs::current_path(before);
    ASSERT_EQ(r.code, 0) << r.both;
    const fs::path out = work / "storm_tornado";
    // The scene it used: printed, and written as scene.json.
    const std::string written = tornado::readTextFile((out / "scene.json").string());
    EXPECT_TRUE(contains(r.out, written)) << r.out;
    EXPECT_TRUE(contains(r.out, "storm_tornado/scene.json")) << r.out;
    const nlohmann::json scene = nlohmann::json::parse(written);
    EXPECT_EQ(scene["name"], "storm");
    EXPECT_EQ(fs::path(scene["output"].get<std::string>()), fs::absolute(out));
    EXPECT_EQ(fs::path(scene["footage"]["path"].get<std::string>()), work / "storm.mp4");
    EXPECT_EQ(scene["footage"]["width"], 480);
    EXPECT_EQ(scene["segment"]["histogram_frames"], 12);
    EXPECT_EQ(scene["fit"]["smooth"], 1.0);
    EXPECT_TRUE(scene["camera"]["match_footage"].get<bool>());
    // Every stage ran, into its folder.
    for (const char* stage : {"segment", "fit", "cache", "render", "preview", "compare"})
        EXPECT_TRUE(contains(r.err, std::string("stage ") + stage + ": done")) << stage << "\n" << r.err;
    EXPECT_TRUE(contains(r.err, "matched camera")) << r.err;
    for (const char* file : {"segment/silhouette.0006.png", "fit/fit.json", "cache/tornado.0001.vdb",
                             "render/tornado.0001.exr", "preview/tornado.0001.exr", "compare/summary.md",
                             "scene.resolved.json"})
        EXPECT_TRUE(fs::exists(out / file)) << file;
    EXPECT_FALSE(fs::exists(out / "cache" / "tornado.0002.vdb"));  // --frames 1
    for (const std::string& name : visibleFiles(out))
        EXPECT_EQ(name.find(".tmp"), std::string::npos) << "temporary left: " << name;
    // Run again from the scene file: the same scene, nothing to redo.
    ASSERT_EQ(again.code, 0) << again.both;
    for (const char* stage : {"segment", "fit", "cache", "render", "preview", "compare"})
        EXPECT_TRUE(contains(again.err, std::string("stage ") + stage + ": up to date, skipped")) << again.err;
    // An edited scene.json is never overwritten by `run CLIP`; `init CLIP --force` starts it again.
    std::string edited = written;
    edited.replace(edited.find("\"histogram_frames\": 12"), 22, "\"histogram_frames\": 6");
    std::ofstream(out / "scene.json") << edited;
    const std::string clip = (work / "storm.mp4").string(), dirFlag = " --out " + out.string();
    r = run("run " + clip + dirFlag + " --frames 1");
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.err, "scene.json exists")) << r.err;
    EXPECT_TRUE(contains(r.err, "tornadovdb run " + (out / "scene.json").string())) << r.err;
    EXPECT_EQ(tornado::readTextFile((out / "scene.json").string()), edited);
    r = run("init " + clip + dirFlag + " --force");
    EXPECT_EQ(r.code, 0) << r.both;
    EXPECT_EQ(tornado::readTextFile((out / "scene.json").string()), written);
    // `init` writes the scene (with --set values) and runs nothing.
    const fs::path other = work / "other";
    r = run("init " + clip + " --out " + other.string() + " --set render.samples=16");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_EQ(visibleFiles(other), std::vector<std::string>{"scene.json"});
    EXPECT_EQ(nlohmann::json::parse(tornado::readTextFile((other / "scene.json").string()))["render"]["samples"], 16);
}

// A clip of three shots filmed by a moving camera: fit reports the shots and writes the
// stabilised movie; the 3D stages take the longest shot and say so, `--shot 7` lists the shots,
// and a fit whose shots are all single frames (a whip pan: nothing registered) is refused.
TEST(CliShots, FitFindsTheShotsAndThe3DStagesTakeOneOrListThem) {
    tornado::test::ScratchDir dir("tornadovdb_cli_shots");
    const fs::path d = dir.path();
    RunResult r = run("--quiet synth --out " + (d / "synth").string() +
                      " --size 320 --height 180 --frames 18 --cut-every 6 --camera-pan-x 1 --camera-zoom 0.004 "
                      "--camera-roll 0.1 --camera-jitter 1");
    ASSERT_EQ(r.code, 0) << r.both;
    const fs::path fit = d / "fit";
    r = run("fit " + (d / "synth" / "clip.mp4").string() + " --out " + fit.string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.out, "shots: shot 1: frames 1-6")) << r.out;
    EXPECT_TRUE(contains(r.out, "stabilised.mp4")) << r.out;
    EXPECT_TRUE(fs::exists(fit / "stabilised.mp4"));
    EXPECT_TRUE(contains(r.err, "frame 7 starts shot 2")) << r.err;
    const tornado::FitSequence seq = tornado::readFitJson((fit / "fit.json").string());
    ASSERT_EQ(seq.shots.size(), 3u);

    r = run("shape " + (fit / "fit.json").string() + " --out " + (d / "shape").string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err, "use shot 1 of 3 (frames 1-6, reference 1, the longest)")) << r.err;
    r = run("shape " + (fit / "fit.json").string() + " --shot 2 --out " + (d / "shape2").string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(fs::exists(d / "shape2" / "funnel.0007.obj"));
    EXPECT_FALSE(fs::exists(d / "shape2" / "funnel.0001.obj"));
    for (const std::string& cmd : {"shape " + (fit / "fit.json").string() + " --out " + (d / "s7").string(),
                                  "cache --fit " + (fit / "fit.json").string() + " --out " + (d / "c7").string()}) {
        r = run(cmd + " --shot 7");
        EXPECT_EQ(r.code, 2) << r.both;
        EXPECT_TRUE(contains(r.err, "--shot 7: there is no such shot, expected 'longest' or a shot number 1-3")) << r.err;
        EXPECT_TRUE(contains(r.err, "shot 3: frames 13-18")) << r.err;
    }

    // Every shot a single frame.
    nlohmann::json j = nlohmann::json::parse(std::ifstream(fit / "fit.json"));
    j["shots"] = nlohmann::json::array();
    for (const auto& f : j["frames"]) {
        const int n = f["frame"].get<int>();
        j["shots"].push_back({{"first", n}, {"last", n}, {"reference", n}});
    }
    const fs::path whip = d / "whip.json";
    std::ofstream(whip) << j.dump();
    for (const std::string& cmd : {"shape " + whip.string() + " --out " + (d / "sw").string(),
                                  "extend " + whip.string() + " --frames 40 --out " + (d / "long.json").string(),
                                  "cache --fit " + whip.string() + " --out " + (d / "cw").string()}) {
        r = run(cmd);
        EXPECT_EQ(r.code, 3) << cmd << "\n" << r.both;
        EXPECT_TRUE(contains(r.err, "is a single frame; the 3D stages need a shot of at least 2 frames")) << r.err;
        EXPECT_TRUE(contains(r.err, "every shot is a single frame (frames 1, 2, 3, 4, 5")) << r.err;
    }
}

// ---- issue 28 ----------------------------------------------------------------------------

namespace {

std::string slurpFile(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// Mean absolute difference of two images of one size (RGB in [0, 1]); 1 when the sizes differ.
double meanAbsDifference(const fs::path& a, const fs::path& b) {
    const tornado::ImageF x = tornado::readImageRGB(a.string()), y = tornado::readImageRGB(b.string());
    if (x.width() != y.width() || x.height() != y.height()) return 1;
    double sum = 0;
    for (size_t i = 0; i < x.data().size(); ++i) sum += std::fabs(double(x.data()[i]) - double(y.data()[i]));
    return sum / double(x.data().size());
}

}  // namespace

// `cache --nvdb` wrote no deck.####.nvdb, and a `cache --up z --nvdb` file rendered sideways
// unless --vdb-up z was given: the deck is written too, and the up axis is read from the grids'
// maps (Z up: the picture equals the one with --vdb-up z); a Y-up .nvdb with our .vdb beside it
// renders upright without a word, and one that cannot tell renders Y up with a warning.
TEST(CliNanoVdb, CacheWritesTheDeckAndAZUpFileRendersUprightWithoutVdbUp) {
    tornado::test::ScratchDir dir("tornado_cli_nvdb");
    const fs::path fit = fs::path(dir.path()) / "fit.json";
    tornado::writeFitJson(fit.string(), tornado::testing::syntheticFit(2));
    for (const std::string up : {"z", "y"}) {
        SCOPED_TRACE("--up " + up);
        const fs::path cache = fs::path(dir.path()) / ("cache_" + up);
        RunResult r = run("-q cache --fit " + fit.string() + " --out " + cache.string() +
                          " --frames 1 --voxel-size 4 --nvdb --up " + up);
        ASSERT_EQ(r.code, 0) << r.both;
        for (const char* f : {"tornado.0001.nvdb", "deck.0001.nvdb"}) EXPECT_TRUE(fs::exists(cache / f)) << f;
        const std::string scene = "render --vdb " + (cache / "tornado.0001.nvdb").string() + " --volume " +
                                  (cache / "deck.0001.nvdb").string() + " --res 64x48 --spp 1 --out ";
        const fs::path autoUp = cache / "auto.png", given = cache / "given.png", other = cache / "other.png";
        r = run(scene + autoUp.string());
        ASSERT_EQ(r.code, 0) << r.both;
        EXPECT_FALSE(contains(r.err, "records no up axis")) << r.err;
        ASSERT_EQ(run(scene + given.string() + " --vdb-up " + up).code, 0);
        ASSERT_EQ(run(scene + other.string() + " --vdb-up " + (up == "z" ? "y" : "z")).code, 0);
        EXPECT_EQ(slurpFile(autoUp), slurpFile(given)) << "auto does not read --up " << up;
        EXPECT_GT(meanAbsDifference(autoUp, other), 0.01) << "the other axis should change the picture";
    }
    // Without our .vdb beside it an axis-aligned .nvdb cannot tell its up axis: Y, and a warning.
    const fs::path alone = fs::path(dir.path()) / "alone.nvdb";
    fs::copy_file(fs::path(dir.path()) / "cache_y" / "tornado.0001.nvdb", alone);
    const RunResult r = run("render --vdb " + alone.string() + " --res 32x24 --spp 1 --out " +
                            (fs::path(dir.path()) / "alone.png").string());
    EXPECT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err, "alone.nvdb: a NanoVDB file records no up axis")) << r.err;
    EXPECT_TRUE(contains(r.err, "--vdb-up z")) << r.err;
}

// Issue 28, item 10: the messages that misled. Every command's --help lists every exit code (6
// was missing); init's refusal keeps the --out given and quotes what the shell would split; the
// scene line says how to run it (nothing ran yet); a bad --set on a clip is the command line's,
// not a scene.json never written; --frames names the first frame out of range; a flag of another
// stage names its --set; counts agree with their nouns.
TEST_F(Cli, MessagesNameWhatTheUserTypedAndQuoteWhatTheyMayCopy) {
    const std::vector<std::string> commands = {"run", "init", "synth", "segment", "fit", "shape",
                                               "extend", "cache", "render", "preview", "compare"};
    for (const std::string& cmd : commands) {
        const RunResult r = run(cmd + " --help");
        EXPECT_EQ(r.code, 0) << cmd;
        for (const char* code : {"0 success", "2 usage", "3 bad input", "4 output not writable", "5 refused",
                                 "6 another run holds the output folder", "70 internal"})
            EXPECT_TRUE(contains(r.out, code)) << cmd << " --help lacks '" << code << "':\n" << r.out;
    }
    // A clip and an output folder with a space in their names.
    const fs::path work = dir_ / "messages";
    fs::create_directories(work);
    const fs::path clipCopy = work / "my storm.mp4";
    fs::copy_file(clip(), clipCopy, fs::copy_options::overwrite_existing);
    const fs::path out = work / "my out";
    RunResult r = run("-q init '" + clipCopy.string() + "' --out '" + out.string() + "'");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.out, "to run it after editing it: tornadovdb run '" + (out / "scene.json").string() + "'"))
        << r.out;
    EXPECT_FALSE(contains(r.out, "run it again")) << r.out;
    {
        auto j = nlohmann::json::parse(slurpFile(out / "scene.json"));
        j["render"]["samples"] = 3;  // edited by hand
        std::ofstream(out / "scene.json") << j.dump(2);
    }
    r = run("-q init '" + clipCopy.string() + "' --out '" + out.string() + "'");
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.err, "tornadovdb init '" + clipCopy.string() + "' --out '" + out.string() + "' --force"))
        << r.err;
    EXPECT_TRUE(contains(r.err, "tornadovdb run '" + (out / "scene.json").string() + "'")) << r.err;
    // A bad --set on a clip: named as the command line's, with the nearest key.
    const fs::path fresh = work / "fresh";
    r = run("-q run '" + clipCopy.string() + "' --out '" + fresh.string() + "' --set density.octaves=5");
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.err, "the scene for " + clipCopy.string() + " with the --set values (nothing written)"))
        << r.err;
    EXPECT_TRUE(contains(r.err, "did you mean \"density.fbm.octaves\"")) << r.err;
    EXPECT_FALSE(contains(r.err, (fresh / "scene.json").string())) << r.err;
    EXPECT_FALSE(fs::exists(fresh));
    // The clip has 8 frames: 9 is the first one --frames 7-10 asks for that it does not have.
    r = run("-q --check run '" + clipCopy.string() + "' --out '" + fresh.string() + "' --frames 7-10");
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.err, "asks for frame 9 ")) << r.err;
    // Another stage's flag given to run: its scene key, with the value.
    r = run("run '" + clipCopy.string() + "' --spp 3");
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.err, "unknown flag --spp (a scene value: --set render.samples=3)")) << r.err;
    EXPECT_FALSE(contains(r.err, "unexpected argument 3")) << r.err;
    // Counts: a 2-frame shot extended to 3 frames takes at most a jump or two.
    const fs::path fit = work / "fit.json";
    tornado::writeFitJson(fit.string(), tornado::testing::syntheticFit(6));
    r = run("-q extend " + fit.string() + " --frames 7 --out " + (work / "long.json").string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_FALSE(contains(r.out, "1 jumps")) << r.out;
    EXPECT_FALSE(contains(r.out, "1 frames")) << r.out;
    EXPECT_TRUE(contains(r.out, "7 frames")) << r.out;
    // A 4-frame shot cannot wait 30 frames between jumps: a warning saying so, no negative cost.
    tornado::writeFitJson(fit.string(), tornado::testing::syntheticFit(4));
    r = run("extend " + fit.string() + " --frames 96 --out " + (work / "long.json").string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_FALSE(contains(r.out, "jump cost -")) << r.out;
    EXPECT_TRUE(contains(r.err, "the shot has 4 usable frames, fewer than extend.mean_run_frames (30)")) << r.err;
}

namespace {

/// Channels `names` of an EXR, interleaved, with its size; empty when unreadable.
std::vector<float> exrChannels(const fs::path& path, const std::vector<std::string>& names, int& w, int& h) {
    auto in = OIIO::ImageInput::open(path.string());
    if (!in) return {};
    const OIIO::ImageSpec& spec = in->spec();
    w = spec.width;
    h = spec.height;
    std::vector<float> all(size_t(w) * size_t(h) * size_t(spec.nchannels));
    in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data());
    std::vector<float> out;
    std::vector<int> idx;
    for (const std::string& n : names) idx.push_back(spec.channelindex(n));
    for (int i : idx)
        if (i < 0) return {};
    for (size_t p = 0; p < size_t(w) * size_t(h); ++p)
        for (int i : idx) out.push_back(all[p * size_t(spec.nchannels) + size_t(i)]);
    return out;
}

/// `run scenes/default.json --frames 1` (the matched view over the synthetic clip), once, with
/// the extra --set values; returns its output folder.
fs::path defaultSceneRun(const std::string& name, const std::string& sets) {
    const fs::path out = fs::temp_directory_path() / ("tornadovdb_cli_default_" + name + "_" + std::to_string(getpid()));
    if (!fs::exists(out / "preview" / "tornado.0001.exr")) {
        const RunResult r = run("-q run " + (fs::path(TORNADO_TEST_DATA_DIR) / ".." / ".." / "scenes" / "default.json").string() +
                                " --out " + out.string() + " --frames 1 --only preview " + sets);
        EXPECT_EQ(r.code, 0) << r.both;
    }
    return out;
}

/// Mean R, G, B of the preview's beauty where its funnel covers (funnel.A > 0.5), and the count.
std::array<double, 4> funnelColour(const fs::path& exr) {
    int w = 0, h = 0;
    const std::vector<float> px = exrChannels(exr, {"R", "G", "B", "funnel.A"}, w, h);
    std::array<double, 4> sum{0, 0, 0, 0};
    for (size_t i = 0; i + 3 < px.size(); i += 4)
        if (px[i + 3] > 0.5f) {
            for (int c = 0; c < 3; ++c) sum[size_t(c)] += px[i + size_t(c)];
            sum[3] += 1;
        }
    for (int c = 0; c < 3 && sum[3] > 0; ++c) sum[size_t(c)] /= sum[3];
    return sum;
}

}  // namespace

// Issue 28, item 5: an extended frame's preview lost the footage's colour (a pale beige funnel
// where the same frame unextended is the footage's blue-grey): it reads its colour through its
// extend.source_frame, as the cache does. The funnel's hue (blue over red) is the unextended one's.
TEST(CliPreview, AnExtendedFrameIsColouredFromItsSourceFrame) {
    const fs::path plain = defaultSceneRun("plain", "");
    const fs::path extended = defaultSceneRun("extended", "--set extend.frames=96");
    const std::array<double, 4> a = funnelColour(plain / "preview" / "tornado.0001.exr");
    const std::array<double, 4> b = funnelColour(extended / "preview" / "tornado.0001.exr");
    ASSERT_GT(a[3], 200) << "the unextended funnel covers too few pixels";
    ASSERT_GT(b[3], 200) << "the extended funnel covers too few pixels";
    const double hueA = a[2] / a[0], hueB = b[2] / b[0];
    EXPECT_GT(hueA, 1.0) << "the footage's funnel is blue-grey";
    EXPECT_NEAR(hueB, hueA, 0.1 * hueA) << "extended B/R " << hueB << " against " << hueA;
    EXPECT_NEAR(b[1], a[1], 0.25 * a[1]) << "extended G " << b[1] << " against " << a[1];
    fs::remove_all(extended);
    fs::remove_all(plain);
}

// Issue 28, item 11: bright dotted pixels in the ground's left and right edge columns of every
// default-scene preview (up to 0.64 against 0.25): the pixel-centre ray of an edge column lands a
// rounding outside the plate's texel centres and got the procedural ground. Every ground column
// now matches its neighbours.
TEST(CliPreview, TheGroundsEdgeColumnsMatchTheirNeighbours) {
    const fs::path plain = defaultSceneRun("plain", "");
    int w = 0, h = 0;
    const std::vector<float> g = exrChannels(plain / "preview" / "tornado.0001.exr", {"ground.R", "ground.G", "ground.B"}, w, h);
    ASSERT_FALSE(g.empty());
    // The ground's rows: the bottom fifth of the frame.
    const auto columnMean = [&](int x, double& peak) {
        double sum = 0;
        peak = 0;
        int n = 0;
        for (int y = h - h / 5; y < h; ++y) {
            const size_t i = (size_t(y) * size_t(w) + size_t(x)) * 3;
            const double l = (g[i] + g[i + 1] + g[i + 2]) / 3;
            sum += l;
            peak = std::max(peak, l);
            ++n;
        }
        return sum / n;
    };
    double peakIn = 0, peak = 0;
    double inner = 0;
    for (int x = 2; x < w - 2; ++x) inner += columnMean(x, peak), peakIn = std::max(peakIn, peak);
    inner /= double(w - 4);
    for (int x : {0, 1, w - 2, w - 1}) {
        const double m = columnMean(x, peak);
        EXPECT_LT(m, 1.3 * inner) << "column " << x << ": mean " << m << " against " << inner << " inside";
        EXPECT_LT(peak, 1.5 * peakIn) << "column " << x << ": peak " << peak << " against " << peakIn << " inside";
    }
    fs::remove_all(plain);
}

// Issue 28, item 11: the preview's storm base shows no light streak above the cloud base. The
// segmentation's base is one row for the frame; where the cloud's own edge lies higher (the right
// half of the default clip) the plate's rows just above that row are sky and the cloud's lit rim,
// which the deck took as its colour. Going down the top half of the frame the rows only brighten
// (the deck's base, then the sky), as in the render: no row may be darker than one above it.
TEST(CliPreview, TheDecksBaseShowsNoLightStreak) {
    const fs::path plain = defaultSceneRun("plain", "");
    int w = 0, h = 0;
    const std::vector<float> px = exrChannels(plain / "preview" / "tornado.0001.exr", {"R", "G", "B"}, w, h);
    ASSERT_FALSE(px.empty());
    double brightest = 0, worstFall = 0;
    int worstRow = -1;
    for (int y = 0; y < h / 2; ++y) {
        double sum = 0;
        for (int x = w - w * 2 / 5; x < w; ++x) {
            const size_t i = (size_t(y) * size_t(w) + size_t(x)) * 3;
            sum += (px[i] + px[i + 1] + px[i + 2]) / 3;
        }
        const double mean = sum / double(w * 2 / 5);
        if (brightest - mean > worstFall) worstFall = brightest - mean, worstRow = y;
        brightest = std::max(brightest, mean);
    }
    EXPECT_LT(worstFall, 0.02) << "row " << worstRow << " is " << worstFall << " darker than a row above it";
}

// Issue 28, item 10: `run --prepare` readies the per-frame stages' folders without a frame, and
// said "stage render: up to date, skipped" with render/ empty.
TEST(CliPrepare, StagesReadiedWithoutAFrameAreNotReportedUpToDate) {
    tornado::test::ScratchDir dir("tornado_cli_prepare");
    const RunResult r = run("run " + (fs::path(TORNADO_TEST_DATA_DIR) / ".." / ".." / "scenes" / "default.json").string() +
                            " --out " + dir.path() + " --prepare");
    ASSERT_EQ(r.code, 0) << r.both;
    for (const char* stage : {"render", "preview"}) {
        EXPECT_FALSE(contains(r.err, std::string("stage ") + stage + ": up to date")) << r.err;
        EXPECT_TRUE(contains(r.err, std::string("stage ") + stage + ": folder readied, no frame made")) << r.err;
    }
}

// `plate CLIP`: the clean plate of the frames asked for (after the analysis stages), as EXRs of
// the working size; up to date on a second run, redone when a plate.* key changes.
TEST_F(Cli, PlateWritesTheCleanPlateOfTheFramesAskedForAndSkipsWhenUpToDate) {
    const fs::path out = dir_ / "plate";
    RunResult r = run("plate " + clip() + " --out " + out.string() + " --frames 2-4");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.out, "clean plate: " + (out / "plate" / "clean.####.exr").string())) << r.out;
    EXPECT_TRUE(contains(r.err, "stage plate: done")) << r.err;
    EXPECT_TRUE(contains(r.err, "% inpainted")) << r.err;
    for (int f : {2, 3, 4}) {
        int w = 0, h = 0;
        const std::vector<float> px = exrChannels(tornado::framePath((out / "plate").string(), "clean", f, "exr"),
                                                  {"R", "G", "B"}, w, h);
        EXPECT_EQ(w, 240) << f;
        EXPECT_EQ(h, 180) << f;
        EXPECT_EQ(px.size(), size_t(240 * 180 * 3)) << f;
    }
    for (int f : {1, 5})
        EXPECT_FALSE(fs::exists(tornado::framePath((out / "plate").string(), "clean", f, "exr"))) << f;
    for (const char* stage : {"cache", "render", "preview"}) EXPECT_FALSE(fs::exists(out / stage)) << stage;
    r = run("plate " + clip() + " --out " + out.string() + " --frames 2-4");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err, "stage plate: up to date, skipped")) << r.err;
    EXPECT_TRUE(contains(r.err, "stage segment: up to date, skipped")) << r.err;
    r = run("plate " + clip() + " --out " + out.string() + " --frames 2-4 --set plate.margin=0.05");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err, "stage plate: done")) << r.err;
}

/// `init` of the fixture's clip into dir/name: the folder, its scene.json ready to run.
fs::path initClipScene(const fs::path& dir, const std::string& clip, const std::string& name) {
    const fs::path out = dir / name;
    const RunResult init = run("-q init " + clip + " --out " + out.string());
    EXPECT_EQ(init.code, 0) << init.both;
    return out;
}

/// Frame 4 of out/scene.json run with `args`, then `channels` of its EXR `exr` (under out),
/// 240 wide as the fixture's clip.
std::vector<float> runFrame4(const fs::path& out, const std::string& args, const std::string& exr,
                             const std::vector<std::string>& channels) {
    const RunResult r = run("-q run " + (out / "scene.json").string() + " --frames 4 " + args);
    EXPECT_EQ(r.code, 0) << args << ": " << r.both;
    int w = 0, h = 0;
    std::vector<float> px = exrChannels(out / exr, channels, w, h);
    EXPECT_EQ(w, 240) << args;
    return px;
}

// Issue 26: the storm base in the matched render is the footage's own (the clean plate projected
// onto the deck as its radiance, cache.plate_radiance): where the deck covers the view alone, the
// render is the clean plate there; lit by our sun and sky instead (plate_radiance off) it is not.
TEST_F(Cli, TheMatchedStormBaseIsTheCleanPlatesOwn) {
    const fs::path out = initClipScene(dir_, clip(), "storm_base");
    const auto baseDistance = [&](const std::string& radiance, size_t& n) {
        const std::vector<float> px =
            runFrame4(out, "--only render --set render.samples=1 --set cache.plate_radiance=" + radiance,
                      "render/tornado.0004.exr", {"R", "G", "B", "volume.A", "funnel.A"});
        int cw = 0, ch = 0;
        const int w = 240, h = int(px.size() / (5 * 240));
        const std::vector<float> clean = exrChannels(out / "plate" / "clean.0004.exr", {"R", "G", "B"}, cw, ch);
        EXPECT_EQ(w, cw);
        EXPECT_EQ(h, ch);
        // The storm base: the rows above the frame's cloud base (less the plate analysis's margin,
        // where the deck takes its colour from) that the deck covers alone and opaque.
        double base = -1;
        const nlohmann::json report = nlohmann::json::parse(std::ifstream(out / "segment" / "segment_report.json"));
        for (const auto& f : report.at("frames"))
            if (f.at("frame").get<int>() == 4) base = f.at("cloud_base_row").get<double>();
        EXPECT_GT(base, 10) << "the synthetic clip has a storm base: " << report.dump().substr(0, 400);
        const int lowest = int(base) - tornado::plateRegionMarginRows(h);
        // Away from the funnel's columns: in front of its top the deck hangs the lowering that
        // hides the dome above the fit's top row, coloured by the cloud beside the funnel.
        std::vector<char> funnelColumn(size_t(w), 0);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                if (px[(size_t(y) * size_t(w) + size_t(x)) * 5 + 4] > 0.01f)
                    for (int k = std::max(0, x - 4); k <= std::min(w - 1, x + 4); ++k) funnelColumn[size_t(k)] = 1;
        double d = 0;
        n = 0;
        for (int y = 0; y < lowest && w == cw && h == ch; ++y)
            for (int x = 0; x < w; ++x) {
                const size_t i = size_t(y) * size_t(w) + size_t(x);
                if (funnelColumn[size_t(x)] || px[i * 5 + 3] < 0.99f || px[i * 5 + 4] > 0.01f) continue;
                ++n;
                for (size_t c = 0; c < 3; ++c) d += std::abs(px[i * 5 + c] - clean[i * 3 + c]);
            }
        return n ? d / double(3 * n) : 1.0;
    };
    size_t n = 0, nLit = 0;
    const double shown = baseDistance("true", n), lit = baseDistance("false", nLit);
    std::printf("storm base against the clean plate: %.4f over %zu px (lit: %.4f over %zu px)\n", shown, n, lit, nLit);
    ASSERT_GT(n, 1000u) << "the deck covers the top of the frame";
    EXPECT_LT(shown, 0.008) << "the matched view shows the footage's own storm base";
    EXPECT_GT(lit, 1.5 * shown) << "lit by our light the base is not the footage's";
}

// Issue 26: the sprite preview reads the plate by the render's rule: its ground is the clean plate
// (render.background clean) or the footage (plate) where the two differ (the funnel's foot and
// its dust, removed from the clean plate).
TEST_F(Cli, ThePreviewsGroundIsTheCleanPlateUnlessTheFootageIsTheBackground) {
    const fs::path out = initClipScene(dir_, clip(), "preview_plate");
    const auto ground = [&](const std::string& background) {
        return runFrame4(out, "--only plate,preview --set render.background=" + background, "preview/tornado.0004.exr",
                         {"ground.R", "ground.G", "ground.B"});
    };
    const std::vector<float> onClean = ground("clean"), onPlate = ground("plate");
    int w = 0, h = 0;
    const std::vector<float> clean = exrChannels(out / "plate" / "clean.0004.exr", {"R", "G", "B"}, w, h);
    ASSERT_EQ(clean.size(), size_t(240 * 180 * 3));
    ASSERT_EQ(onClean.size(), clean.size());
    ASSERT_EQ(onPlate.size(), clean.size());
    tornado::FootageOptions fo;
    fo.workingWidth = w;
    tornado::Footage footage(clip(), fo);
    const tornado::ImageF frame = footage.read(4);
    // The ground pixels where the clean plate is not the footage: the preview's ground is its plate
    // times the same shading either way, so on clean it is the clean plate's where on plate the
    // footage's (onClean * footage = onPlate * clean), and the two differ.
    double mismatch = 0, level = 0, apart = 0;
    size_t n = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const size_t i = (size_t(y) * size_t(w) + size_t(x)) * 3;
            double diff = 0;
            for (int c = 0; c < 3; ++c) diff += std::abs(clean[i + size_t(c)] - tornado::srgbDecode(frame.at(x, y, c)));
            if (diff < 0.02 || !(onPlate[i] > 0.01f)) continue;
            ++n;
            for (int c = 0; c < 3; ++c) {
                const double foot = tornado::srgbDecode(frame.at(x, y, c)), cl = clean[i + size_t(c)];
                mismatch += std::abs(onClean[i + size_t(c)] * foot - onPlate[i + size_t(c)] * cl);
                level += onPlate[i + size_t(c)] * cl;
                apart += std::abs(onClean[i + size_t(c)] - onPlate[i + size_t(c)]);
            }
        }
    ASSERT_GT(n, 10u) << "the clean plate removes the funnel's foot from the ground";
    std::printf("preview ground where the clean plate is not the footage: %zu px, mismatch %.4f of the level, apart %.4f\n",
                n, mismatch / level, apart / double(3 * n));
    EXPECT_LT(mismatch / level, 0.05) << "background clean: the clean plate's ground; plate: the footage's";
    EXPECT_GT(apart / double(3 * n), 0.01) << "the two grounds differ there";
}

// render.background: what the matched render shows where its rays leave the scene (no volume,
// no ground in front): the footage (plate), the clean plate (clean), the procedural sky (sky,
// smooth along a row where the footage is noisy) or nothing (none: black and transparent).
TEST_F(Cli, RenderBackgroundShowsThePlateTheCleanPlateTheSkyOrNothing) {
    const fs::path out = initClipScene(dir_, clip(), "background");
    const auto render = [&](const std::string& value) {
        return runFrame4(out, "--only render --set render.samples=1 --set render.background=" + value,
                         "render/tornado.0004.exr", {"R", "G", "B", "A", "ground.R", "ground.G"});
    };
    const std::vector<float> plate = render("plate"), clean = render("clean"), sky = render("sky"),
                             none = render("none");
    int w = 0, h = 0;
    const std::vector<float> cleanPlate = exrChannels(out / "plate" / "clean.0004.exr", {"R", "G", "B"}, w, h);
    ASSERT_EQ(cleanPlate.size(), size_t(240 * 180 * 3));
    tornado::FootageOptions fo;
    fo.workingWidth = w;
    tornado::Footage footage(clip(), fo);
    const tornado::ImageF frame = footage.read(4);
    ASSERT_EQ(frame.width(), w);
    // The pixels that see the background in every render: no volume, no ground.
    double dPlate = 0, dClean = 0, dSkyFootage = 0, noneMax = 0;
    size_t n = 0;
    double rowSpread = 0;
    int rows = 0;
    for (int y = 0; y < h; ++y) {
        float lo = 1e9f, hi = -1e9f;
        int inRow = 0;
        for (int x = 0; x < w; ++x) {
            const size_t i = (size_t(y) * size_t(w) + size_t(x)) * 6;
            bool background = true;
            for (const std::vector<float>* v : {&plate, &clean, &sky, &none})
                background = background && (*v)[i + 3] < 1e-3f && (*v)[i + 4] == 0 && (*v)[i + 5] == 0;
            if (!background) continue;
            ++n;
            ++inRow;
            for (int c = 0; c < 3; ++c) {
                const float foot = tornado::srgbDecode(frame.at(x, y, c));
                dPlate += std::abs(plate[i + size_t(c)] - foot);
                dClean += std::abs(clean[i + size_t(c)] - cleanPlate[(size_t(y) * size_t(w) + size_t(x)) * 3 + size_t(c)]);
                dSkyFootage += std::abs(sky[i + size_t(c)] - foot);
                noneMax = std::max(noneMax, double(std::abs(none[i + size_t(c)])));
            }
            lo = std::min(lo, sky[i]), hi = std::max(hi, sky[i]);
        }
        if (inRow > 20) rowSpread = std::max(rowSpread, double(hi - lo)), ++rows;
    }
    ASSERT_GT(n, 2000u) << "the renders show the background in enough pixels";
    ASSERT_GT(rows, 10);
    EXPECT_LT(dPlate / double(3 * n), 0.01) << "plate: the footage";
    EXPECT_LT(dClean / double(3 * n), 0.01) << "clean: the clean plate";
    EXPECT_GT(dSkyFootage / double(3 * n), 0.01) << "sky: not the footage";
    EXPECT_LT(rowSpread, 0.01) << "sky: smooth along every row";
    // (The pixels chosen let a trace of volume through: alpha < 1e-3.)
    EXPECT_LT(noneMax, 2e-3) << "none: black, where the others show a sky of 0.3 and more";
    // Where the funnel stood the clean plate is not the footage.
    EXPECT_FALSE(clean == plate);
}

// Issue 24: a front-lit (bright) funnel on a dark storm is found with the defaults: `segment`
// picks the bright side by itself and says so in segment_report.json; --polarity dark overrides it.
TEST_F(Cli, SegmentPicksTheBrightSideOfAFrontLitFunnel) {
    const fs::path d = dir_ / "frontlit";
    RunResult r = run("--quiet synth --preset frontlit --out " + (d / "synth").string() + " --size 240 --height 180 --frames 6");
    ASSERT_EQ(r.code, 0) << r.both;
    r = run("--quiet segment " + (d / "synth" / "clip.mp4").string() + " --out " + (d / "auto").string());
    ASSERT_EQ(r.code, 0) << r.both;
    const nlohmann::json report = nlohmann::json::parse(std::ifstream(d / "auto" / "segment_report.json"));
    EXPECT_EQ(report["polarity"], "bright");
    EXPECT_EQ(report["options"]["polarity"], "auto");
    for (int f = 1; f <= 6; ++f) {
        const tornado::Mask ours = tornado::readMask(tornado::framePath((d / "auto").string(), "silhouette", f, "png"));
        const tornado::Mask truth = tornado::readMask(tornado::framePath((d / "synth" / "truth").string(), "silhouette", f, "png"));
        EXPECT_GE(tornado::maskIoU(ours, truth), 0.9) << "frame " << f;
    }
    // The dark side finds no funnel in it: the override is honoured (exit 3, no funnel).
    r = run("--quiet segment " + (d / "synth" / "clip.mp4").string() + " --polarity dark --out " + (d / "dark").string());
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.err, "no funnel")) << r.err;
}
