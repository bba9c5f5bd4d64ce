// `tornadovdb preview` and `tornadovdb compare` end to end: outputs, and bad input refused with
// clear messages, a non-zero exit and no output written.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

#include <OpenImageIO/imageio.h>
#include <nlohmann/json.hpp>

#include "../common/movie_probe.h"
#include "../common/scratch_dir.h"
#include "../shape/synthetic_fit.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/color.h"
#include "tornado/core/image_io.h"
#include "tornado/preview/compare.h"
#include "tornado/render/exr_output.h"

namespace fs = std::filesystem;

namespace {

struct ToolRun {
    int code;
    std::string out, err;
};

std::string slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

ToolRun tool(const std::string& args, const std::string& dir) {
    const std::string cmd = std::string(TORNADOVDB_EXE) + " -q " + args + " >" + dir + "/stdout.txt 2>" + dir + "/stderr.txt";
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(dir + "/stdout.txt"), slurp(dir + "/stderr.txt")};
}

using tornado::test::ScratchDir;

/// Mean volume-layer luminance over the pixels both EXRs cover (volume.A > 0.5 in each) and the
/// number of such pixels.
std::pair<double, double> meanVolumeLuminance(const std::string& a, const std::string& b, size_t& pixels) {
    const auto read = [](const std::string& path, std::vector<float>& v, int& w, int& h) {
        auto in = OIIO::ImageInput::open(path);
        if (!in) return false;
        w = in->spec().width;
        h = in->spec().height;
        const int c = in->spec().channelindex("volume.R");
        if (c < 0 || in->spec().channelindex("volume.A") != c + 3) return false;
        v.resize(size_t(w) * size_t(h) * 4);
        return in->read_image(0, 0, c, c + 4, OIIO::TypeDesc::FLOAT, v.data());
    };
    std::vector<float> va, vb;
    int wa = 0, ha = 0, wb = 0, hb = 0;
    pixels = 0;
    if (!read(a, va, wa, ha) || !read(b, vb, wb, hb) || wa != wb || ha != hb) return {0, 0};
    double la = 0, lb = 0;
    for (size_t i = 0; i < va.size(); i += 4) {
        if (!(va[i + 3] > 0.5f && vb[i + 3] > 0.5f)) continue;
        la += tornado::rec709Luminance<double>(va[i], va[i + 1], va[i + 2]);
        lb += tornado::rec709Luminance<double>(vb[i], vb[i + 1], vb[i + 2]);
        ++pixels;
    }
    return pixels ? std::make_pair(la / double(pixels), lb / double(pixels)) : std::make_pair(0.0, 0.0);
}

// Looking down the funnel (sun at 45 degrees, the default sky) the renderer shows its top and its
// inside bright: open to the sky and the sun, and its unbiased reference mode agrees (single
// scattering alone gives 0.25 of the march's 0.32 there). The preview lit every sprite with a
// constant 0.15 of the sky and drew them dark grey, at 0.3 of the render's brightness. Now the
// inside sees the sky through the top opening; from the side nothing changes. The render draws the
// funnel's VDB alone, so the preview draws no deck either (from above the deck hides the funnel in
// the preview, as a render with the deck's VDB).
TEST(PreviewCli, FromAboveAndFromTheSideThePreviewIsAsBrightAsTheRender) {
    ScratchDir dir("preview_above");
    const std::string fit = std::string(TORNADO_TEST_DATA_DIR) + "/default_fit.json";
    ASSERT_EQ(tool("cache --fit " + fit + " --frames 1 --voxel-size 2 --out " + dir.path() + "/cache", dir.path()).code, 0);
    const std::pair<std::string, std::string> views[] = {{"above", "--position 0,800,1 --look-at 0,0,0"},
                                                         {"side", "--position 0,200,1300 --look-at -20,200,0"}};
    for (const auto& [name, view] : views) {
        const std::string r = dir.path() + "/" + name + "_render.exr", p = dir.path() + "/" + name + "_preview.####.exr";
        ToolRun run = tool("render --vdb " + dir.path() + "/cache/tornado.0001.vdb --out " + r + " --res 240x180 --spp 4 " + view,
                           dir.path());
        ASSERT_EQ(run.code, 0) << run.err;
        run = tool("preview --fit " + fit + " --frames 1 --no-deck --out " + p + " --res 240x180 " + view, dir.path());
        ASSERT_EQ(run.code, 0) << run.err;
        size_t pixels = 0;
        const auto [render, preview] = meanVolumeLuminance(r, dir.path() + "/" + name + "_preview.0001.exr", pixels);
        std::printf("%s: mean volume luminance render %.4f preview %.4f (%.2f) over %zu pixels\n", name.c_str(), render,
                    preview, preview / render, pixels);
        ASSERT_GT(pixels, size_t(500)) << name;
        EXPECT_GT(preview, 0.7 * render) << name;
        EXPECT_LT(preview, 1.4 * render) << name;
    }
}

/// A frame EXR written by the renderer's writer: a disc of `value` on black, alpha 1 inside.
void writeDisc(const std::string& path, int w, int h, float value, float cx, double seconds) {
    tornado::render::Framebuffer fb(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float dx = float(x) - cx * float(w), dy = float(y) - 0.5f * float(h);
            const bool in = dx * dx + dy * dy < 0.09f * float(h * h);
            float* b = fb.px(fb.beauty, 4, x, y);
            float* v = fb.px(fb.volume, 4, x, y);
            for (int c = 0; c < 3; ++c) b[c] = v[c] = in ? value : 0.f;
            b[3] = v[3] = in ? 1.f : 0.f;
        }
    tornado::render::CameraOptions co;
    const tornado::render::Camera cam(co, w, h, tornado::BBox3{});
    tornado::render::FrameMetadata meta;
    meta.renderSeconds = seconds;
    tornado::render::writeFrameExr(path, fb, cam, meta, tornado::render::AovOptions{});
}

// A render with a deck writes the funnel's own alpha as funnel.A: compare measures that against the
// silhouette (the deck's alpha covers the sky above the funnel) and keeps volume.A for the look's
// storm-base alpha; a render without one has no funnel.A and both are volume.A.
TEST(CompareCli, SilhouetteIsMeasuredOnTheFunnelsOwnAlpha) {
    const ScratchDir scratch("tornado_compare_funnel_alpha");
    const std::string& dir = scratch.path();
    const int w = 32, h = 16;
    tornado::render::Framebuffer fb(w, h);
    fb.mainAlpha.resize(size_t(w) * size_t(h));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            fb.px(fb.volume, 4, x, y)[3] = y < h / 2 ? 1.f : 0.f;             // the deck: the top half
            fb.mainAlpha[size_t(y) * w + x] = x >= 10 && x < 14 ? 1.f : 0.f;  // the funnel: a column
        }
    const tornado::render::Camera cam(tornado::render::CameraOptions{}, w, h, tornado::BBox3{});
    tornado::render::writeFrameExr(dir + "/with.exr", fb, cam, tornado::render::FrameMetadata{}, tornado::render::AovOptions{});
    const tornado::preview::RenderedFrame f = tornado::preview::readRenderedFrame(dir + "/with.exr", 1);
    EXPECT_EQ(f.alpha.at(0, 0), 1.f);
    EXPECT_EQ(f.alpha.at(0, h - 1), 0.f);
    EXPECT_EQ(f.funnelAlpha.at(0, 0), 0.f) << "the deck is not the funnel";
    EXPECT_EQ(f.funnelAlpha.at(11, h - 1), 1.f);
    fb.mainAlpha.clear();
    tornado::render::writeFrameExr(dir + "/without.exr", fb, cam, tornado::render::FrameMetadata{}, tornado::render::AovOptions{});
    const tornado::preview::RenderedFrame g = tornado::preview::readRenderedFrame(dir + "/without.exr", 1);
    EXPECT_EQ(g.funnelAlpha.at(0, 0), 1.f) << "no funnel.A: the volume's alpha";
}

TEST(CompareCli, ReportsMetricsImagesAndTheContactSheet) {
    const ScratchDir scratch("tornado_preview_ok");
    const std::string& dir = scratch.path();
    fs::create_directories(dir + "/p");
    fs::create_directories(dir + "/r");
    for (int f : {1, 2, 3}) {
        writeDisc(tornado::framePath(dir + "/p", "tornado", f, "exr"), 64, 36, 0.5f, 0.5f, 0.01);
        writeDisc(tornado::framePath(dir + "/r", "tornado", f, "exr"), 64, 36, 0.5f, f == 1 ? 0.5f : 0.55f, 0.5);
    }
    const ToolRun r = tool("compare --preview " + dir + "/p/tornado.####.exr --render " + dir +
                       "/r/tornado.####.exr --frames 1,3 --out " + dir + "/cmp --panel-width 64", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(slurp(dir + "/cmp/summary.json"));
    ASSERT_EQ(j["frames"].size(), 2u);
    EXPECT_EQ(j["frames"][0]["frame"], 1);
    EXPECT_NEAR(j["frames"][0]["ssim"].get<double>(), 1.0, 1e-6);
    EXPECT_NEAR(j["frames"][0]["alpha_iou"].get<double>(), 1.0, 1e-9);
    EXPECT_LT(j["frames"][1]["alpha_iou"].get<double>(), 1.0);
    EXPECT_NEAR(j["frames"][1]["speedup"].get<double>(), 50.0, 0.01);
    EXPECT_NE(r.out.find("| 3 |"), std::string::npos) << r.out;
    for (const char* f : {"summary.md", "contact_sheet.png", "side_by_side.0001.png", "difference.0003.png"})
        EXPECT_TRUE(fs::exists(dir + "/cmp/" + f)) << f;
    // The documented form (docs/usage.md, compare): folders (each holding one EXR frame sequence) instead of patterns.
    const ToolRun folders = tool("compare --preview " + dir + "/p --render " + dir + "/r --frames 1,3 --out " + dir +
                                 "/cmp2 --panel-width 64", dir);
    ASSERT_EQ(folders.code, 0) << folders.err;
    const nlohmann::json j2 = nlohmann::json::parse(slurp(dir + "/cmp2/summary.json"));
    ASSERT_EQ(j2["frames"].size(), 2u);
    for (size_t i = 0; i < 2; ++i)
        for (const char* key : {"frame", "rmse", "ssim", "alpha_iou", "speedup"}) EXPECT_EQ(j2["frames"][i][key], j["frames"][i][key]) << key;
    // A folder with two sequences is ambiguous: refused, naming them.
    writeDisc(dir + "/r/other.0001.exr", 64, 36, 0.5f, 0.5f, 0.5);
    const ToolRun two = tool("compare --preview " + dir + "/p --render " + dir + "/r --frames 1 --out " + dir + "/cmp3", dir);
    EXPECT_EQ(two.code, 2) << two.err;
    EXPECT_NE(two.err.find("other.####.exr"), std::string::npos) << two.err;
    EXPECT_NE(two.err.find("tornado.####.exr"), std::string::npos) << two.err;
}

// With footage and silhouettes, each image is measured against the footage frame: a render that
// is the footage (a grey disc on black, the disc its silhouette) measures ~0 everywhere and has
// no alpha in the storm base; a preview whose disc is brighter and shifted does not.
TEST(CompareCli, LooksLikeTheFootageFiguresPerFrame) {
    const ScratchDir scratch("tornado_compare_look");
    const std::string& dir = scratch.path();
    for (const char* d : {"/p", "/r", "/clip", "/sil"}) fs::create_directories(dir + d);
    const int w = 64, h = 36;
    for (int f : {1, 2}) {
        writeDisc(tornado::framePath(dir + "/p", "tornado", f, "exr"), w, h, 0.8f, 0.55f, 0.01);
        writeDisc(tornado::framePath(dir + "/r", "tornado", f, "exr"), w, h, 0.5f, 0.5f, 0.5);
        tornado::ImageF frame(w, h, 3, 0.f);
        tornado::Mask sil(w, h, 1, 0);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const float dx = float(x) - 0.5f * float(w), dy = float(y) - 0.5f * float(h);
                if (dx * dx + dy * dy >= 0.09f * float(h * h)) continue;
                sil.at(x, y) = 255;
                for (int c = 0; c < 3; ++c) frame.at(x, y, c) = tornado::srgbEncode(0.5f);
            }
        tornado::writeImage8(tornado::framePath(dir + "/clip", "frame", f, "png"), frame);
        tornado::writeMask(tornado::framePath(dir + "/sil", "silhouette", f, "png"), sil);
    }
    const ToolRun r = tool("compare --preview " + dir + "/p/tornado.####.exr --render " + dir + "/r/tornado.####.exr" +
                       " --footage " + dir + "/clip/frame.####.png --silhouettes " + dir + "/sil --frames 1,2 --out " +
                       dir + "/cmp", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(slurp(dir + "/cmp/summary.json"));
    ASSERT_EQ(j["frames"].size(), 2u);
    EXPECT_TRUE(j.contains("look_regions"));
    for (const auto& f : j["frames"]) {
        const auto& rl = f["look"]["render"];
        EXPECT_LT(rl["lab_inside"].get<double>(), 1.0) << rl;
        EXPECT_LT(rl["lab_storm_base"].get<double>(), 1.0) << rl;
        EXPECT_LT(rl["lab_ground"].get<double>(), 1.0) << rl;
        EXPECT_NEAR(rl["alpha_storm_base"].get<double>(), 0.0, 1e-6) << rl;
        EXPECT_TRUE(rl["row_luminance_r"].is_null()) << "a flat disc has no luminance profile: " << rl;
        const auto& pl = f["look"]["preview"];
        EXPECT_GT(pl["lab_inside"].get<double>(), 10.0) << pl;
        EXPECT_GT(pl["pixels"]["storm_base"].get<int>(), 20) << pl;
    }
    EXPECT_NE(r.out.find("## Looks like the footage"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("| 2 | render | 1.000 |"), std::string::npos) << r.out;
}

// The hero views: compare renders the cache from 45 and 90 degrees round the funnel (the render's
// camera turned about the funnel's axis, the same distance and height), as contact-sheet rows,
// PNGs and detail figures; --turntable writes a full turn as a movie of the asked frames.
TEST(CompareCli, HeroViewsAndTheTurntableFromTheCache) {
    const ScratchDir scratch("tornado_compare_hero");
    const std::string& dir = scratch.path();
    tornado::writeFitJson(dir + "/fit.json", tornado::testing::syntheticFit(1));
    ASSERT_EQ(tool("cache --fit " + dir + "/fit.json --frames 1 --voxel-size 2 --out " + dir + "/cache", dir).code, 0);
    fs::create_directories(dir + "/r");
    const ToolRun rr = tool("render --vdb " + dir + "/cache/tornado.0001.vdb --out " + dir +
                                "/r/tornado.0001.exr --res 96x54 --spp 1 --position 0,60,700 --look-at 0,60,0 --fov 40",
                            dir);
    ASSERT_EQ(rr.code, 0) << rr.err;
    // Without the cache there is nothing to turn: refused before any output.
    const ToolRun no = tool("compare --preview " + dir + "/r --render " + dir + "/r --frames 1 --out " + dir + "/no --turntable", dir);
    EXPECT_EQ(no.code, 2) << no.err;
    EXPECT_NE(no.err.find("--vdb"), std::string::npos) << no.err;
    EXPECT_FALSE(fs::exists(dir + "/no"));
    const ToolRun r = tool("compare --preview " + dir + "/r --render " + dir + "/r --frames 1 --out " + dir +
                               "/cmp --panel-width 96 --vdb " + dir + "/cache/tornado.####.vdb --hero-spp 2 --turntable",
                           dir);
    ASSERT_EQ(r.code, 0) << r.err;
    for (const char* f : {"hero_045.0001.png", "hero_090.0001.png", "turntable.mp4", "contact_sheet.png"})
        EXPECT_TRUE(fs::exists(dir + "/cmp/" + f)) << f;
    const nlohmann::json j = nlohmann::json::parse(slurp(dir + "/cmp/summary.json"));
    const auto& heroes = j["frames"][0]["detail"]["heroes"];
    ASSERT_EQ(heroes.size(), 2u) << j.dump();
    EXPECT_EQ(heroes[0]["turn_degrees"].get<double>(), 45.0);
    EXPECT_EQ(heroes[1]["turn_degrees"].get<double>(), 90.0);
    for (const auto& h : heroes) EXPECT_GT(h["rows"].get<int>(), 8) << "the funnel is in view: " << h;
    EXPECT_NE(r.out.find("## Seen from round the funnel"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("90 deg round"), std::string::npos) << r.out;
    const tornado::test::DecodedMovie m = tornado::test::decodeMovie(dir + "/cmp/turntable.mp4");
    EXPECT_EQ(m.frames.size(), 48u);
    EXPECT_EQ(m.width, 96);
    // The contact sheet has two more rows than without the cache.
    const ToolRun plain = tool("compare --preview " + dir + "/r --render " + dir + "/r --frames 1 --out " + dir +
                                   "/plain --panel-width 96", dir);
    ASSERT_EQ(plain.code, 0) << plain.err;
    int hw = 0, hh = 0, pw = 0, ph = 0;
    {
        const tornado::ImageF a = tornado::readImageRGB(dir + "/cmp/contact_sheet.png"), b = tornado::readImageRGB(dir + "/plain/contact_sheet.png");
        hw = a.width(), hh = a.height(), pw = b.width(), ph = b.height();
    }
    EXPECT_EQ(hw, pw);
    EXPECT_GT(hh, ph + 2 * 50) << "two rows of 54-px panels at width 96";
}

// The turned camera keeps its distance from the funnel's axis and its height, and turns
// counter-clockwise seen from above (+Z toward +X), looking at the axis.
TEST(CompareCli, HeroCameraTurnsRoundTheAxisAtItsDistanceAndHeight) {
    tornado::render::CameraOptions o;
    o.autoFrame = false;
    o.position = {30, 2, 1000};
    o.lookAt = {30, 150, 0};
    o.fovDegrees = 50;
    const tornado::render::Camera cam(o, 160, 90, tornado::BBox3{});
    const tornado::render::CameraOptions t = tornado::render::turnedCamera(cam, o, 90, 30, 0);
    EXPECT_NEAR(t.position.x, 1030, 1e-6);
    EXPECT_NEAR(t.position.y, 2, 1e-6);
    EXPECT_NEAR(t.position.z, 0, 1e-6);
    EXPECT_NEAR(t.lookAt.x, 30, 1e-3) << "the view stays on the axis";
    EXPECT_NEAR(t.lookAt.z, 0, 1e-3);
    EXPECT_NEAR(t.fovDegrees, 50, 1e-3);
    const tornado::render::CameraOptions h = tornado::render::turnedCamera(cam, o, 45, 30, 0);
    EXPECT_NEAR(std::hypot(h.position.x - 30, h.position.z), 1000, 1e-6);
    EXPECT_GT(h.position.x, 30);
    EXPECT_GT(h.position.z, 0);
}

TEST(CompareCli, MissingFrameIsRefusedNamingFileAndFrame) {
    const ScratchDir scratch("tornado_preview_missing");
    const std::string& dir = scratch.path();
    fs::create_directories(dir + "/p");
    for (int f : {1, 2}) {
        writeDisc(tornado::framePath(dir + "/p", "tornado", f, "exr"), 32, 18, 0.5f, 0.5f, 0.01);
        writeDisc(tornado::framePath(dir, "render", f, "exr"), 32, 18, 0.5f, 0.5f, 0.5);
    }
    const ToolRun r = tool("compare --preview " + dir + "/p/tornado.####.exr --render " + dir +
                       "/render.####.exr --frames 1,7 --out " + dir + "/cmp", dir);
    EXPECT_EQ(r.code, 3) << r.err;
    EXPECT_NE(r.err.find("frame 7"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("tornado.0007.exr"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("found frames 1-2"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/cmp")) << "no output for a refused comparison";
}

TEST(CompareCli, DifferentSizesAreRefusedWithBothSizes) {
    const ScratchDir scratch("tornado_preview_sizes");
    const std::string& dir = scratch.path();
    writeDisc(dir + "/p.0001.exr", 64, 36, 0.5f, 0.5f, 0.01);
    writeDisc(dir + "/r.0001.exr", 32, 18, 0.5f, 0.5f, 0.5);
    const ToolRun r = tool("compare --preview " + dir + "/p.####.exr --render " + dir + "/r.####.exr --frames 1 --out " +
                       dir + "/cmp", dir);
    EXPECT_EQ(r.code, 3) << r.err;
    EXPECT_NE(r.err.find("32x18"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("64x36"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("frame 1"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/cmp"));
}

TEST(PreviewCli, WritesEveryFrameWithRenderSecondsInTheHeader) {
    const ScratchDir scratch("tornado_preview_preview");
    const std::string& dir = scratch.path();
    tornado::writeFitJson(dir + "/fit.json", tornado::testing::syntheticFit(4));
    const ToolRun r = tool("preview --fit " + dir + "/fit.json --out " + dir + "/pv/t.####.exr --res 96x54 --particles 400 "
                       "--sheath-particles 100 --sprites 2 --png --frames 2-4", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    for (int f : {2, 3, 4}) {
        const std::string exr = tornado::framePath(dir + "/pv", "t", f, "exr");
        ASSERT_TRUE(fs::exists(exr)) << exr;
        EXPECT_TRUE(fs::exists(tornado::framePath(dir + "/pv", "t", f, "png")));
        const tornado::preview::RenderedFrame fr = tornado::preview::readRenderedFrame(exr, f);
        EXPECT_EQ(fr.rgb.width(), 96);
        EXPECT_EQ(fr.alphaChannel, "volume.A");
        EXPECT_GT(fr.renderSeconds, 0);
        EXPECT_EQ(fr.mode, "sprite-preview");
    }
    EXPECT_FALSE(fs::exists(tornado::framePath(dir + "/pv", "t", 1, "exr")));
    const ToolRun bad = tool("preview --fit " + dir + "/fit.json --out " + dir + "/pv2/t.####.exr --frames 3-9", dir);
    EXPECT_EQ(bad.code, 3) << bad.err;
    EXPECT_NE(bad.err.find("9"), std::string::npos) << bad.err;
    EXPECT_FALSE(fs::exists(dir + "/pv2"));
}

// Render and preview frame an auto-framed camera on the same box (the density sources' bounds,
// which the cache records in each VDB): the two EXRs carry the same camera matrices.
TEST(PreviewCli, AutoFramedPreviewAndRenderShareOneCamera) {
    const ScratchDir scratch("tornado_preview_framing");
    const std::string& dir = scratch.path();
    tornado::writeFitJson(dir + "/fit.json", tornado::testing::syntheticFit(2));
    ASSERT_EQ(tool("cache --fit " + dir + "/fit.json --out " + dir + "/c --voxel-size 2 --frames 1", dir).code, 0);
    ASSERT_EQ(tool("render --vdb " + dir + "/c/tornado.0001.vdb --out " + dir + "/r.exr --res 64x48 --spp 1", dir).code, 0);
    const ToolRun p = tool("preview --fit " + dir + "/fit.json --out " + dir + "/p/t.####.exr --res 64x48 --frames 1 "
                           "--voxel-size 2 --particles 100 --sheath-particles 10 --skirt-particles 10 --sprites 1", dir);
    ASSERT_EQ(p.code, 0) << p.err;
    const auto a = tornado::preview::readRenderedFrame(dir + "/r.exr", 1).worldToCamera;
    const auto b = tornado::preview::readRenderedFrame(tornado::framePath(dir + "/p", "t", 1, "exr"), 1).worldToCamera;
    ASSERT_EQ(a.size(), 16u);
    ASSERT_EQ(b.size(), 16u);
    for (size_t i = 0; i < 16; ++i) EXPECT_NEAR(a[i], b[i], 1e-4 * (1 + std::abs(a[i]))) << "worldToCamera[" << i << "]";
}

// The tests above leave nothing behind when they pass (their folders would pile up in /tmp):
// they run again in a child of this binary whose TMPDIR is an empty folder, which must stay so.
TEST(PreviewCliTests, PassingTestsLeaveNoFolderInTheTempDir) {
    const ScratchDir tmp("tornado_preview_tmpdir");
    const std::string cmd = "TMPDIR='" + tmp.path() + "' '" + fs::read_symlink("/proc/self/exe").string() +
                            "' --gtest_filter='CompareCli.*:PreviewCli.*' 2>&1";
    std::string out;
    FILE* child = ::popen(cmd.c_str(), "r");
    ASSERT_NE(child, nullptr);
    char buf[4096];
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, child)) > 0;) out.append(buf, n);
    const int status = ::pclose(child);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << out;
    for (const auto& e : fs::directory_iterator(tmp.path())) ADD_FAILURE() << "left behind: " << e.path();
}

}  // namespace
