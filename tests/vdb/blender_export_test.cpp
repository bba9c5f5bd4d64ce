// `tornadovdb export --blender` end to end: a handheld synthetic clip run through the matched
// view, exported as a .blend (saved by Blender headless), rendered in Cycles at one frame: the
// funnel's matte (the transparent film's alpha) must lay over our own matched render's (its
// volume alpha) with IoU >= 0.85. Skips when Blender is not installed.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <OpenImageIO/imageio.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "../common/run_tool.h"
#include "../common/scratch_dir.h"
#include "tornado/core/atomic_file.h"

namespace fs = std::filesystem;

namespace {

/// One channel of an image file as floats (w x h), or empty when the file or channel is missing.
std::vector<float> channel(const std::string& path, const std::string& name, int& w, int& h) {
    std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::open(path);
    if (!in) return {};
    const OIIO::ImageSpec& spec = in->spec();
    const int c = spec.channelindex(name);
    if (c < 0) return {};
    w = spec.width;
    h = spec.height;
    // All channels, then the one (a channel range of a file of mixed channel types reads wrong).
    const size_t n = size_t(spec.nchannels);
    std::vector<float> all(size_t(w) * h * n), v(size_t(w) * h);
    if (!in->read_image(0, 0, 0, int(n), OIIO::TypeDesc::FLOAT, all.data())) return {};
    for (size_t i = 0; i < v.size(); ++i) v[i] = all[i * n + size_t(c)];
    return v;
}

/// `scene` (JSON text) run into dir/out and exported with `flags` into dir/export; the export folder.
fs::path runAndExport(const tornado::test::ScratchDir& dir, const std::string& sceneText, const std::string& flags) {
    const fs::path scene = fs::path(dir.path()) / "scene.json", run = fs::path(dir.path()) / "out";
    std::ofstream(scene) << sceneText;
    tornado::test::ToolRun r = tornado::test::runTool("--quiet run " + scene.string() + " --out " + run.string());
    EXPECT_EQ(r.code, 0) << r.both;
    const fs::path dest = fs::path(dir.path()) / "export";
    r = tornado::test::runTool("export " + scene.string() + " --set output=" + run.string() + " " + flags + " --out " +
                               dest.string());
    EXPECT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(fs::exists(dest / "shot.blend")) << r.both;
    return dest;
}

/// Blender's Cycles render (8 samples) of frame `frame` of `blend` as dir/blender_####.png: its path.
std::string renderBlend(const tornado::test::ScratchDir& dir, const fs::path& blend, int frame) {
    std::string out;
    const std::string png = (fs::path(dir.path()) / "blender_####").string();
    EXPECT_EQ(tornado::test::shell("blender -b " + blend.string() +
                                       " --python-expr \"import bpy; bpy.context.scene.cycles.samples = 8\" -o " + png +
                                       " -F PNG -x 1 -f " + std::to_string(frame),
                                   out),
              0)
        << out;
    char name[32];
    std::snprintf(name, sizeof name, "blender_%04d.png", frame);
    return (fs::path(dir.path()) / name).string();
}

}  // namespace

/// Skips the test (GTEST_SKIP must be in its body) where Blender is not installed.
#define SKIP_WITHOUT_BLENDER()                                                                                      \
    do {                                                                                                         \
        std::string which;                                                                                       \
        if (tornado::test::shell("command -v blender", which) != 0)                                              \
            GTEST_SKIP() << "blender is not installed; install it with TORNADO_WITH_BLENDER=1 bash tools/install_deps.sh"; \
    } while (0)

TEST(BlenderExport, TheSavedBlendRendersTheFunnelOverOurMatchedRender) {
    SKIP_WITHOUT_BLENDER();
    tornado::test::ScratchDir dir("tornadovdb_blender_export");
    const fs::path run = fs::path(dir.path()) / "out";
    const fs::path dest = runAndExport(dir, R"({"version": 1, "name": "handheld",
        "footage": {"synthetic": {"width": 240, "height": 180, "frames": 8, "seed": 5,
                    "camera_pan_x": 2.0, "camera_pan_y": -0.5, "camera_zoom": 0.006, "camera_roll_degrees": 0.15}},
        "cache": {"voxel_size_m": 3},
        "deck": {"enabled": false},
        "camera": {"match_footage": true},
        "render": {"samples": 2, "debris": {"count": 0}},
        "preview": {"enabled": false}, "compare": {"enabled": false}})", "--blender");
    ASSERT_TRUE(fs::exists(dest / "shot_blender.py"));
    ASSERT_TRUE(fs::exists(dest / "shot.blend"));
    for (const auto& e : fs::directory_iterator(dest))  // no temporary left beside them
        EXPECT_NE(e.path().filename().string()[0], '.') << e.path();

    const int frame = 6;
    const std::string png = renderBlend(dir, dest / "shot.blend", frame);
    int bw = 0, bh = 0, rw = 0, rh = 0;
    const std::vector<float> blenderA = channel(png, "A", bw, bh);
    const std::vector<float> ourA =
        channel(tornado::framePath((run / "render").string(), "tornado", frame, "exr"), "volume.A", rw, rh);
    ASSERT_FALSE(blenderA.empty()) << "Blender wrote no readable " << png;
    ASSERT_FALSE(ourA.empty());
    ASSERT_EQ(bw, rw);
    ASSERT_EQ(bh, rh);
    size_t both = 0, either = 0, ours = 0;
    for (size_t i = 0; i < ourA.size(); ++i) {
        const bool a = blenderA[i] > 0.5f, b = ourA[i] > 0.5f;
        both += a && b;
        either += a || b;
        ours += b;
    }
    ASSERT_GT(ours, 500u) << "the funnel should cover a good part of the frame";
    const double iou = double(both) / double(either);
    std::printf("frame %d: Blender's funnel matte against our render's: IoU %.3f (%zu px ours, %zu both, %zu either)\n", frame, iou, ours, both, either);
    EXPECT_GE(iou, 0.85);
}

// Issue 26: the storm base in the exported .blend is the footage's own, as in our matched render
// (its Cd the radiance the matched camera saw: Blender's deck absorbs and emits it): where the deck
// covers our render alone, Blender's Cycles render of the .blend has our render's colour there.
TEST(BlenderExport, TheDecksColourInBlenderIsOurMatchedRendersStormBase) {
    SKIP_WITHOUT_BLENDER();
    tornado::test::ScratchDir dir("tornadovdb_blender_deck");
    const fs::path run = fs::path(dir.path()) / "out";
    const fs::path dest = runAndExport(dir, R"({"version": 1, "name": "deck",
        "footage": {"synthetic": {"width": 240, "height": 180, "frames": 4, "seed": 5}},
        "cache": {"voxel_size_m": 3},
        "camera": {"match_footage": true},
        "render": {"samples": 2, "debris": {"count": 0}},
        "preview": {"enabled": false}, "compare": {"enabled": false}})", "--blender --json");
    ASSERT_TRUE(fs::exists(dest / "shot.blend"));
    bool deckRadiance = false;
    const nlohmann::json shot = nlohmann::json::parse(tornado::readTextFile((dest / "shot.json").string()));
    for (const auto& v : shot.at("volumes"))
        if (v.at("name").get<std::string>() == "deck")
            for (const auto& g : v.at("radiance_grids")) deckRadiance = deckRadiance || g.get<std::string>() == "Cd";
    EXPECT_TRUE(deckRadiance) << "the deck's Cd is recorded as radiance";
    const int frame = 2;
    const std::string bpath = renderBlend(dir, dest / "shot.blend", frame);
    int bw = 0, bh = 0, rw = 0, rh = 0;
    std::vector<float> blender[3], ours[3];
    const std::string rpath = tornado::framePath((run / "render").string(), "tornado", frame, "exr");
    const char* names[3] = {"R", "G", "B"};
    for (int c = 0; c < 3; ++c) {
        blender[c] = channel(bpath, names[c], bw, bh);
        ours[c] = channel(rpath, names[c], rw, rh);
    }
    const std::vector<float> volumeA = channel(rpath, "volume.A", rw, rh), funnelA = channel(rpath, "funnel.A", rw, rh);
    ASSERT_FALSE(blender[0].empty()) << "Blender wrote no readable " << bpath;
    ASSERT_EQ(bw, rw);
    ASSERT_EQ(bh, rh);
    ASSERT_FALSE(funnelA.empty());
    double d = 0, level = 0;
    size_t n = 0;
    for (size_t i = 0; i < volumeA.size(); ++i) {
        if (volumeA[i] < 0.99f || funnelA[i] > 0.01f) continue;  // the deck alone
        ++n;
        for (int c = 0; c < 3; ++c) {
            // Blender's PNG is sRGB (view transform Standard); ours linear.
            const float o = ours[c][i] <= 0.0031308f ? 12.92f * ours[c][i]
                                                      : 1.055f * std::pow(ours[c][i], 1 / 2.4f) - 0.055f;
            d += std::abs(blender[c][i] - o);
            level += o;
        }
    }
    ASSERT_GT(n, 500u) << "the deck covers the top of the frame";
    std::printf("frame %d: Blender's deck against our render's: mean |sRGB difference| %.4f (our level %.3f) over %zu px\n",
                frame, d / double(3 * n), level / double(3 * n), n);
    EXPECT_LT(d / double(3 * n), 0.04);
}
