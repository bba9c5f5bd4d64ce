#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/json_fields.h"
#include "tornado/scene/clip_scene.h"
#include "tornado/scene/scene.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {
/// What parseScene says of `text` with the override `set` ("" when it parses).
std::string problemsWith(const std::string& text, const std::string& set) {
    try {
        parseScene(text, "/s/x.json", {set});
    } catch (const Error& e) {
        return e.what();
    }
    return "";
}

std::string problemsOf(const std::string& text) {
    try {
        parseScene(text, "/scenes/test.json");
    } catch (const InputError& e) {
        return e.what();
    }
    return "";
}
bool has(const std::string& s, const std::string& w) { return s.find(w) != std::string::npos; }
}  // namespace

TEST(Scene, MinimalSceneGetsDefaultsAndResolvesPathsFromTheSceneFolder) {
    const Scene s = parseScene(R"({"version": 1, "name": "x", "footage": {"path": "clips/a.mp4"}})", "/scenes/test.json");
    EXPECT_EQ(s.footagePath, "/scenes/clips/a.mp4");
    EXPECT_EQ(s.outputDir, "out/x");
    EXPECT_EQ(s.fit.segments, 20);
    EXPECT_EQ(s.footage.workingWidth, 480);
    EXPECT_FALSE(s.synthetic.has_value());
}

TEST(Scene, AllProblemsAreReportedAtOnceWithPaths) {
    const std::string msg = problemsOf(R"({
        "version": 1,
        "footage": {"path": "a.mp4", "width": -5},
        "segment": {"polarity": "drak", "threshold": 3},
        "fitt": {}
    })");
    EXPECT_TRUE(has(msg, "4 problems")) << msg;
    EXPECT_TRUE(has(msg, "$.footage.width")) << msg;
    EXPECT_TRUE(has(msg, "-5")) << msg;
    EXPECT_TRUE(has(msg, "$.segment.polarity")) << msg;
    EXPECT_TRUE(has(msg, "did you mean \"dark\"")) << msg;
    EXPECT_TRUE(has(msg, "$.segment.threshold")) << msg;
    EXPECT_TRUE(has(msg, "$.fitt: unknown key (did you mean \"fit\"?)")) << msg;
    EXPECT_TRUE(has(msg, "/scenes/test.json")) << msg;
}

TEST(Scene, VersionIsRequiredAndChecked) {
    EXPECT_TRUE(has(problemsOf(R"({"footage": {"path": "a.mp4"}})"), "$.version: missing"));
    EXPECT_TRUE(has(problemsOf(R"({"version": 7, "footage": {"path": "a.mp4"}})"), "found 7, expected 1"));
    EXPECT_TRUE(has(problemsOf("{not json"), "not valid JSON"));
    EXPECT_TRUE(has(problemsOf(R"({"version": 1})"), "$.footage.path: missing"));
}

TEST(Scene, WrongTypesNameWhatWasExpected) {
    // (A number is a frame spec's natural form, "frames": 3; a boolean is not.)
    const std::string msg = problemsOf(R"({"version": 1, "footage": {"path": 5, "frames": true},
                                           "fit": {"hierarchy": [5, "ten"]}})");
    EXPECT_TRUE(has(msg, "$.footage.path: expected a string, found 5")) << msg;
    EXPECT_TRUE(has(msg, "$.footage.frames: expected a string")) << msg;
    EXPECT_TRUE(has(msg, "$.fit.hierarchy[1]")) << msg;
}

TEST(Scene, SyntheticFootageAndEffectiveSceneRoundTrip) {
    const Scene s = parseScene(R"({"version": 1, "name": "d", "output": "o/d",
        "footage": {"synthetic": {"width": 320, "height": 240, "frames": 12, "seed": 9}},
        "segment": {"roi": [1, 2, 300, 200]}, "fit": {"smooth": 1.5}})", "/x/s.json");
    ASSERT_TRUE(s.synthetic.has_value());
    EXPECT_EQ(s.synthetic->width, 320);
    EXPECT_EQ(s.synthetic->seed, 9u);
    EXPECT_EQ(s.footagePath, "o/d/footage/clip.mp4");
    ASSERT_TRUE(s.segment.roi.has_value());
    EXPECT_EQ((*s.segment.roi)[2], 300);
    const Scene again = parseScene(s.toJson().dump(), "/x/s.json");
    EXPECT_EQ(again.toJson(), s.toJson());
    EXPECT_DOUBLE_EQ(again.fit.smoothSigma, 1.5);
}

TEST(Scene, BundledScenesParse) {
    const fs::path dir = fs::path(TORNADO_TEST_DATA_DIR).parent_path().parent_path() / "scenes";
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir)) {
        if (e.path().extension() != ".json") continue;
        EXPECT_NO_THROW(loadScene(e.path().string())) << e.path();
        ++n;
    }
    EXPECT_GE(n, 2);
}

TEST(Suggestions, EditDistanceAndClosestMatch) {
    EXPECT_EQ(editDistance("kitten", "sitting"), 3);
    EXPECT_EQ(closestMatch("segmnt", {"footage", "segment", "fit"}), "segment");
    EXPECT_EQ(closestMatch("zzzzzz", {"footage", "segment", "fit"}), "");
}

TEST(Scene, NumbersTooLargeForJsonAreInputErrors) {
    // Found by tools/fuzz.sh: nlohmann throws out_of_range (not parse_error) for 1e400.
    EXPECT_TRUE(has(problemsOf(R"({"version": 1, "footage": {"path": "a.mp4", "fps": 4833E333333}})"), "not valid JSON"));
}

TEST(Scene, LaterStageSectionsFillTheCacheOptions) {
    const Scene s = parseScene(R"({"version": 1, "footage": {"path": "a.mp4"},
        "extend": {"frames": 500, "seed": 3},
        "shape": {"funnel_height_m": 600},
        "motion": {"path": {"keys": [{"frame": 1, "translate": [0, 0, 0]}, {"frame": 48, "translate": [50, 0, 0]}]}},
        "density": {"fbm": {"octaves": 5}, "layers": [{"density": 2}], "seed": 7},
        "wind": {"model": "rankine", "swirl": "cw", "peak_speed_m_per_s": 60},
        "cache": {"voxel_size_m": 2, "up": "z", "nanovdb": true}})", "/s/x.json");
    EXPECT_EQ(s.extendFrames, 500);
    EXPECT_EQ(s.extend.seed, 3u);
    EXPECT_DOUBLE_EQ(s.cache.shape.funnelHeightMeters, 600);
    EXPECT_EQ(s.cache.motion.path.keys.size(), 2u);
    EXPECT_DOUBLE_EQ(s.cache.density.fbm.octaves, 5);
    ASSERT_EQ(s.cache.density.layers.size(), 1u);
    EXPECT_DOUBLE_EQ(s.cache.density.layers[0].density, 2);
    EXPECT_EQ(s.cache.wind.type, VortexType::Rankine);
    EXPECT_EQ(s.cache.wind.direction, SwirlDirection::Clockwise);
    EXPECT_EQ(s.cache.up, UpAxis::Z);
    EXPECT_TRUE(s.cache.nanovdb);
    const Scene again = parseScene(s.toJson().dump(), "/s/x.json");
    EXPECT_EQ(again.toJson(), s.toJson());
}

TEST(Scene, LaterStageErrorsJoinTheList) {
    const std::string msg = problemsOf(R"({"version": 1, "footage": {"path": "a.mp4"},
        "wind": {"model": "rankin"}, "cache": {"voxel_size_m": -1}, "density": {"layers": []},
        "motion": {"path": {"keys": [{"frame": "one"}]}}})");
    EXPECT_TRUE(has(msg, "$.wind.model")) << msg;
    EXPECT_TRUE(has(msg, "did you mean \"rankine\"")) << msg;
    EXPECT_TRUE(has(msg, "$.cache.voxel_size_m")) << msg;
    EXPECT_TRUE(has(msg, "$.density.layers")) << msg;
    EXPECT_TRUE(has(msg, "motion")) << msg;
}

TEST(Scene, RenderSamplerReachesTheRenderOptionsAndTheEffectiveScene) {
    const Scene d = parseScene(R"({"version": 1, "footage": {"path": "a.mp4"}})", "/s/x.json");
    EXPECT_EQ(d.render.medium.sampler, render::VolumeSampler::Auto);
    EXPECT_EQ(d.toJson()["render"]["medium"]["sampler"], "auto");
    const Scene s = parseScene(R"({"version": 1, "footage": {"path": "a.mp4"},
        "render": {"medium": {"sampler": "nanovdb", "mode": "march"}}})", "/s/x.json");
    EXPECT_EQ(s.render.medium.sampler, render::VolumeSampler::NanoVdb);
    EXPECT_EQ(s.toJson()["render"]["medium"]["sampler"], "nanovdb");
    const Scene again = parseScene(s.toJson().dump(), "/s/x.json");
    EXPECT_EQ(again.render.medium.sampler, render::VolumeSampler::NanoVdb);
    EXPECT_EQ(again.toJson(), s.toJson());
    EXPECT_EQ(parseScene(R"({"version": 1, "footage": {"path": "a.mp4"},
        "render": {"medium": {"sampler": "blocks"}}})", "/s/x.json").render.medium.sampler,
              render::VolumeSampler::Blocks);
}

TEST(Scene, BadRenderSamplerNamesThePathTheValueAndTheChoices) {
    std::string msg = problemsOf(R"({"version": 1, "footage": {"path": "a.mp4"},
        "render": {"medium": {"sampler": "nanovbd"}}})");
    EXPECT_TRUE(has(msg, "$.render.medium.sampler: expected one of \"auto\", \"blocks\", \"nanovdb\", "
                         "found \"nanovbd\" (did you mean \"nanovdb\"?)")) << msg;
    msg = problemsOf(R"({"version": 1, "footage": {"path": "a.mp4"}, "render": {"medium": {"sampler": 2}}})");
    EXPECT_TRUE(has(msg, "$.render.medium.sampler: expected one of \"auto\", \"blocks\", \"nanovdb\", found 2")) << msg;
}

TEST(Scene, FitWarmOptimizerIsReadValidatedAndWritten) {
    const Scene d = parseScene(R"({"version": 1, "footage": {"path": "a.mp4"}})", "/s/x.json");
    EXPECT_EQ(d.fit.warmOptimizer, WarmOptimizer::Blockwise);
    EXPECT_EQ(d.toJson()["fit"]["warm_optimizer"], "blockwise");
    const Scene s = parseScene(R"({"version": 1, "footage": {"path": "a.mp4"},
        "fit": {"warm_optimizer": "simplex"}})", "/s/x.json");
    EXPECT_EQ(s.fit.warmOptimizer, WarmOptimizer::NelderMead);
    EXPECT_EQ(s.toJson()["fit"]["warm_optimizer"], "simplex");
    const Scene again = parseScene(s.toJson().dump(), "/s/x.json");
    EXPECT_EQ(again.fit.warmOptimizer, WarmOptimizer::NelderMead);
    EXPECT_EQ(again.toJson(), s.toJson());
    const std::string msg = problemsOf(R"({"version": 1, "footage": {"path": "a.mp4"},
        "fit": {"warm_optimizer": "nelder-mead"}})");
    EXPECT_TRUE(has(msg, "$.fit.warm_optimizer: expected one of \"blockwise\", \"simplex\", "
                         "found \"nelder-mead\"")) << msg;
}

// The calibration hold of the one-pass segmentation (SegmentOptions::calibrationHoldBytes) is a
// scene key: read, in the effective scene, and in the segment stage's stamp (it decides which
// frames a long clip is calibrated on).
TEST(Scene, SegmentCalibrationHoldIsReadWrittenAndStamped) {
    const std::string text = R"({"version": 1, "footage": {"path": "a.mp4"}})";
    const Scene d = parseScene(text, "/s/x.json");
    EXPECT_EQ(d.segment.calibrationHoldBytes, SegmentOptions{}.calibrationHoldBytes);
    EXPECT_EQ(d.toJson()["segment"]["calibration_hold_bytes"], uint64_t(384) << 20);
    const Scene s = parseScene(text, "/s/x.json", {"segment.calibration_hold_bytes=1000000"});
    EXPECT_EQ(s.segment.calibrationHoldBytes, size_t(1000000));
    EXPECT_EQ(parseScene(s.toJson().dump(), "/s/x.json").segment.calibrationHoldBytes, size_t(1000000));
    EXPECT_NE(stageSettings(s.toJson(), "segment"), stageSettings(d.toJson(), "segment"));
    const std::string msg = problemsOf(R"({"version": 1, "footage": {"path": "a.mp4"},
        "segment": {"calibration_hold_bytes": -1}})");
    EXPECT_TRUE(has(msg, "$.segment.calibration_hold_bytes")) << msg;
}

// --set PATH=VALUE overrides: applied before validation (so they are checked like the file's own
// values), JSON values or bare strings, objects made along the path, and written into the
// effective scene.
TEST(Scene, SetOverridesAreAppliedBeforeValidation) {
    const std::string text = R"({"version": 1, "footage": {"path": "a.mp4"}, "render": {"samples": 4}})";
    const Scene s = parseScene(text, "/s/x.json",
                               {"render.samples=64", "$.render.medium.sampler=nanovdb", "footage.path=b/c.mp4",
                                "density.fbm.octaves=5", "render.width=320"});
    EXPECT_EQ(s.render.samples, 64);
    EXPECT_EQ(s.render.medium.sampler, render::VolumeSampler::NanoVdb);
    EXPECT_EQ(s.render.width, 320);
    EXPECT_EQ(s.cache.density.fbm.octaves, 5);
    EXPECT_EQ(fs::path(s.footagePath).filename().string(), "c.mp4");
    EXPECT_EQ(s.toJson()["render"]["samples"], 64) << "the effective scene carries the override";
    EXPECT_EQ(parseScene(text, "/s/x.json").render.samples, 4) << "no override: the file's value";

    const auto error = [&](const std::string& set) { return problemsWith(text, set); };
    EXPECT_TRUE(has(error("render.sampels=8"), "$.render.sampels: unknown key (did you mean \"samples\"?)"))
        << error("render.sampels=8");
    EXPECT_TRUE(has(error("render.samples=0"), "$.render.samples")) << error("render.samples=0");
    EXPECT_TRUE(has(error("render.samples.x=1"), "$.render.samples is number, not an object"))
        << error("render.samples.x=1");
    EXPECT_TRUE(has(error("render.samples"), "expected PATH=VALUE")) << error("render.samples");
    EXPECT_TRUE(has(error("render..samples=2"), "empty key")) << error("render..samples=2");
}

// Issue 28 item 9: the natural forms of --set. A shot number and frame lists as JSON (a number,
// an array of integers) are what the text keys hold; a key given at the wrong level is named by
// its whole path; a flag maps to the scene key it sets.
TEST(Scene, SetTakesNumbersAndListsForFrameAndShotKeysAndNamesKeysAtTheWrongLevel) {
    const std::string text = R"({"version": 1, "footage": {"path": "a.mp4"}})";
    const Scene s = parseScene(text, "/s/x.json",
                               {"shape.shot=2", "footage.frames=[1,40]", "compare.frames=7", "render.frames=[3,5]"});
    EXPECT_EQ(s.cache.shape.shot, "2");
    EXPECT_EQ(s.footage.frames, "1,40");
    EXPECT_EQ(s.compareFrames, "7");
    EXPECT_EQ(s.renderFrames, "3,5");
    EXPECT_EQ(parseScene(text, "/s/x.json", {"footage.frames=1-40"}).footage.frames, "1-40");
    EXPECT_EQ(parseScene(text, "/s/x.json", {"shape.shot=2"}).toJson(), parseScene(text, "/s/x.json", {"shape.shot=\"2\""}).toJson())
        << "2 and \"2\" are one scene (one stamp)";
    const auto error = [&](const std::string& set) { return problemsWith(text, set); };
    EXPECT_TRUE(has(error("density.octaves=5"), "$.density.octaves: unknown key (did you mean \"density.fbm.octaves\"?)"))
        << error("density.octaves=5");
    EXPECT_TRUE(has(error("shape.shot=2.5"), "$.shape.shot: expected a string")) << error("shape.shot=2.5");
    EXPECT_TRUE(has(error("footage.frames=[1,\"x\"]"), "$.footage.frames")) << error("footage.frames=[1,\"x\"]");
    EXPECT_EQ(sceneKeyOfFlag("--spp", "render"), "render.samples");
    EXPECT_EQ(sceneKeyOfFlag("--voxel-size", "cache"), "cache.voxel_size_m");
    EXPECT_EQ(sceneKeyOfFlag("--octaves", "cache"), "density.fbm.octaves");
    EXPECT_EQ(sceneKeyOfFlag("--no-such-flag"), "");
}

// Stage stamps come from the sections' own declarations: every section feeds a stage, and a
// changed setting changes exactly the stamps of the stages that read it.
TEST(Scene, EverySectionFeedsAStageAndStampsFollowTheSettings) {
    const std::string text = R"({"version": 1, "footage": {"path": "a.mp4"}})";
    const Scene s = parseScene(text, "/s/x.json");
    const nlohmann::json j = s.toJson();
    std::vector<std::string> fed;
    for (const char* stage : {"footage", "segment", "fit", "extend", "plate", "cache", "render", "preview", "compare"})
        for (const std::string& k : sceneSectionsOf(stage)) fed.push_back(k);
    for (auto it = j.begin(); it != j.end(); ++it) {
        if (it.key() == "version" || it.key() == "name" || it.key() == "output") continue;
        EXPECT_NE(std::find(fed.begin(), fed.end(), it.key()), fed.end()) << "section '" << it.key() << "' feeds no stage";
    }
    EXPECT_EQ(sceneSectionsOf("cache"),
              (std::vector<std::string>{"shape", "motion", "density", "deck", "dust", "wind", "cache"}));
    const auto stamps = [&](const std::vector<std::string>& sets) {
        const nlohmann::json e = parseScene(text, "/s/x.json", sets).toJson();
        std::map<std::string, nlohmann::json> out;
        for (const char* stage : {"segment", "fit", "cache", "render", "preview", "compare"})
            out[stage] = stageSettings(e, stage);
        return out;
    };
    const auto base = stamps({});
    const auto changed = [&](const std::string& set) {
        std::vector<std::string> out;
        for (const auto& [stage, v] : stamps({set}))
            if (v != base.at(stage)) out.push_back(stage);
        return out;
    };
    EXPECT_EQ(changed("density.seed=7"), (std::vector<std::string>{"cache", "preview"}));
    EXPECT_EQ(changed("wind.peak_speed_m_per_s=50"), (std::vector<std::string>{"cache", "preview"}));
    EXPECT_EQ(changed("sun.intensity=2"), (std::vector<std::string>{"preview", "render"}));
    EXPECT_EQ(changed("deck.width_m=3000"), (std::vector<std::string>{"cache", "preview"}));  // the preview draws it
    EXPECT_EQ(changed("camera.match_fov_deg=50"), (std::vector<std::string>{"preview", "render"}));
    EXPECT_EQ(changed("render.samples=8"), (std::vector<std::string>{"render"}));
    EXPECT_EQ(changed("segment.open_radius=2"), (std::vector<std::string>{"segment"}));
    EXPECT_EQ(changed("compare.frames=\"1\""), (std::vector<std::string>{"compare"}));
}

// `run CLIP` and `init CLIP` start from the real clip's settings: every section of
// scenes/cone_static.json but its clip, name, output and compared frames (those are its own).
TEST(SceneTest, ClipScenesStartFromTheRealClipsSettings) {
    const std::string file = TORNADO_TEST_DATA_DIR "/../../scenes/cone_static.json";
    nlohmann::json real = nlohmann::json::parse(readTextFile(file));
    real["footage"].erase("path");
    for (const char* own : {"version", "name", "output", "compare"}) real.erase(own);
    EXPECT_EQ(clipSceneDefaults(), real) << "scenes/cone_static.json and clipSceneDefaults() (src/scene/clip_scene.cpp) "
                                            "must hold the same settings";
    EXPECT_TRUE(clipSceneDefaults().at("camera").at("match_footage").get<bool>());  // the matched view
    // A parsed clip scene is the real clip's scene but for those four.
    const nlohmann::json cone = parseScene(readTextFile(file), file).toJson();
    nlohmann::json clip = clipSceneDefaults();
    clip["version"] = 1;
    clip["footage"]["path"] = "/clips/storm.mp4";
    const nlohmann::json parsed = parseScene(clip.dump(), "/out/scene.json").toJson();
    for (const auto& [key, value] : cone.items()) {
        if (key == "name" || key == "output" || key == "compare") continue;
        nlohmann::json a = value, b = parsed.at(key);
        if (key == "footage") a.erase("path"), b.erase("path");
        EXPECT_EQ(a, b) << "section " << key;
    }
}

TEST(SceneTest, ClipArgumentsAndTheirOutputFolders) {
    EXPECT_EQ(clipOutputDir("storms/cone.mp4"), "cone_tornado");
    EXPECT_EQ(clipOutputDir("/a/b/Wedge 2024.MOV"), "Wedge 2024_tornado");
    EXPECT_EQ(clipOutputDir("shots/take_####.png"), "take_tornado");
    EXPECT_EQ(clipOutputDir("shots/take.%04d.png"), "take_tornado");
    EXPECT_EQ(clipOutputDir("/x/shots/####.png"), "shots_tornado");
    EXPECT_TRUE(isSceneFile("scenes/none.json"));  // by its name, even when missing
    EXPECT_TRUE(isSceneFile("A.JSON"));
    EXPECT_FALSE(isSceneFile("storm.mp4"));
    EXPECT_FALSE(isSceneFile("frames/frame.####.png"));
    const fs::path dir = fs::temp_directory_path() / ("tornado_clipargs_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    writeTextFileAtomic((dir / "scene.txt").string(), "  \n{\"version\": 1}");
    writeTextFileAtomic((dir / "notes.txt").string(), "not a scene");
    EXPECT_TRUE(isSceneFile((dir / "scene.txt").string()));  // a scene by its content
    EXPECT_FALSE(isSceneFile((dir / "notes.txt").string()));
    fs::remove_all(dir);
}
