// Integration: a tornadovdb cache renders in a real external renderer. Blender (Cycles, CPU)
// imports the VDB sequence through tools/blender/render_tornado_vdb.py and renders a small
// frame; the volume must be visible where the funnel projects and absent elsewhere.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "../common/run_tool.h"
#include "synthetic_fit.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/image_io.h"
#include "tornado/fields/funnel_density.h"
#include "tornado/vdb/vdb_cache.h"

namespace fs = std::filesystem;
using namespace tornado;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Projects a Y-up world point (written with --up z, so Blender sees (x, -z, y)) to pixels.
bool project(const nlohmann::json& m, const Vec3& p, int W, int H, double& px, double& py) {
    const double q[4] = {p.x, -p.z, p.y, 1};
    double r[4];
    for (int i = 0; i < 4; ++i) {
        r[i] = 0;
        for (int j = 0; j < 4; ++j) r[i] += m[i][j].get<double>() * q[j];
    }
    if (r[3] <= 0) return false;
    px = (r[0] / r[3] * 0.5 + 0.5) * W;
    py = (1 - (r[1] / r[3] * 0.5 + 0.5)) * H;
    return true;
}

/// Marks pixels covered by the projected discs of radius radius(y) around the spine, y in [y0, y1].
template <class RadiusFn>
std::vector<uint8_t> discMask(const nlohmann::json& m, const FunnelShape& s, double y0, double y1, RadiusFn radius,
                              int W, int H) {
    std::vector<uint8_t> mask(size_t(W) * size_t(H), 0);
    for (double y = y0; y <= y1; y += 0.5) {
        const Vec3 c = s.centreAt(y);
        const double r = radius(y);
        double cx, cy;
        if (!project(m, c, W, H, cx, cy)) continue;
        std::vector<double> xs, ys;
        for (int k = 0; k < 48; ++k) {
            double px, py;
            project(m, c + Vec3{r * std::cos(2 * kPi * k / 48), 0, r * std::sin(2 * kPi * k / 48)}, W, H, px, py);
            xs.push_back(px);
            ys.push_back(py);
        }
        // The projected disc is convex: a pixel is inside when it is left of every edge (either winding).
        for (int py = 0; py < H; ++py)
            for (int px = 0; px < W; ++px) {
                int pos = 0, neg = 0;
                for (size_t k = 0; k < xs.size(); ++k) {
                    const size_t l = (k + 1) % xs.size();
                    const double cr = (xs[l] - xs[k]) * (py + 0.5 - ys[k]) - (ys[l] - ys[k]) * (px + 0.5 - xs[k]);
                    (cr >= 0 ? pos : neg)++;
                }
                if (pos == 0 || neg == 0) mask[size_t(py) * W + px] = 1;
            }
    }
    return mask;
}

}  // namespace

TEST(Blender, CacheRendersWhereTheFunnelIs) {
    std::string out;
    if (tornado::test::shell("command -v blender", out) != 0)
        GTEST_SKIP() << "blender is not installed; install it with TORNADO_WITH_BLENDER=1 bash tools/install_deps.sh";
    const fs::path dir = fs::temp_directory_path() / ("tornadovdb_blender_" + std::to_string(getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    const FitSequence seq = test::syntheticSequence(3);
    writeFitJson((dir / "fit.json").string(), seq);
    out.clear();
    ASSERT_EQ(tornado::test::shell(std::string(TORNADOVDB_EXE) + " --quiet cache --fit " + (dir / "fit.json").string() + " --out " +
                        (dir / "cache").string() + " --funnel-height 100 --voxel-size 1 --up z --no-deck --no-dust",
                    out),
              0)
        << out;
    const int W = 160, H = 120;
    const std::string png = (dir / "render.png").string(), cam = (dir / "camera.json").string();
    out.clear();
    const int rc = tornado::test::shell("blender -b --factory-startup -noaudio -P " + std::string(TORNADO_BLENDER_SCRIPT) +
                             " -- --vdb " + (dir / "cache" / "tornado.0001.vdb").string() + " --frame 2 --up z --res " +
                             std::to_string(W) + "x" + std::to_string(H) + " --samples 8 --background 0 --out " + png +
                             " --camera-json " + cam,
                         out);
    ASSERT_EQ(rc, 0) << out;
    ASSERT_TRUE(fs::exists(png)) << out;
    const ImageF img = readImageRGB(png);
    ASSERT_EQ(img.width(), W);
    ASSERT_EQ(img.height(), H);
    const nlohmann::json m = nlohmann::json::parse(readTextFile(cam))["world_to_ndc"];

    // Inside: the funnel wall (radius rf) between the skirt and the top fade. Outside: beyond the
    // density's support (band reach + 3 m) at every height.
    CacheOptions o;
    o.fitPath = (dir / "fit.json").string();
    o.shape.funnelHeightMeters = 100;
    const FrameContext ctx = makeFrameContext(o, seq, seq.frames[1]);
    const FunnelShape& s = ctx.shape;
    const FunnelDensity field(o.density, o.wind, s, ctx.timeSeconds, 1.0);
    const auto inside = discMask(m, s, 0.15 * s.topY(), 0.85 * s.topY(), [&](double y) { return 0.9 * s.radiusAt(y); }, W, H);
    const auto support = discMask(m, s, 0, s.topY(), [&](double y) { return field.band(y, s.radiusAt(y)).rMax + 3; }, W, H);
    double sumIn = 0, sumOut = 0;
    size_t nIn = 0, nOut = 0, litIn = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const double lum = (img.at(x, y, 0) + img.at(x, y, 1) + img.at(x, y, 2)) / 3;
            if (inside[size_t(y) * W + x]) {
                sumIn += lum;
                ++nIn;
                litIn += lum > 0.05;
            } else if (!support[size_t(y) * W + x]) {
                sumOut += lum;
                ++nOut;
            }
        }
    ASSERT_GT(nIn, 500u) << "the funnel should cover a good part of the frame";
    ASSERT_GT(nOut, 500u);
    const double meanIn = sumIn / nIn, meanOut = sumOut / nOut;
    std::printf("blender render: mean luminance inside %.3f (lit %.0f %%), outside %.4f\n", meanIn,
                100.0 * litIn / nIn, meanOut);
    EXPECT_GT(meanIn, 0.08);
    EXPECT_GT(double(litIn) / nIn, 0.6);
    EXPECT_LT(meanOut, 0.02);
    EXPECT_NE(out.find("volumes tornado\n"), std::string::npos) << "without a deck only the funnel is imported:\n" << out;

    // With the storm's deck (its own sequence beside the funnel's): the script imports it too and
    // Cycles renders it: over the funnel, with a black world, it takes the sun from the funnel
    // (the deck's lit top faces away from this camera; what shows is its shadow).
    out.clear();
    ASSERT_EQ(tornado::test::shell(std::string(TORNADOVDB_EXE) + " --quiet cache --fit " + (dir / "fit.json").string() + " --out " +
                        (dir / "cache_deck").string() +
                        " --funnel-height 100 --voxel-size 1 --up z --deck-width 600 --deck-depth 600 --deck-voxel-size 4",
                    out),
              0)
        << out;
    ASSERT_TRUE(fs::exists(dir / "cache_deck" / "deck.0002.vdb"));
    const std::string png2 = (dir / "render_deck.png").string();
    out.clear();
    ASSERT_EQ(tornado::test::shell("blender -b --factory-startup -noaudio -P " + std::string(TORNADO_BLENDER_SCRIPT) + " -- --vdb " +
                        (dir / "cache_deck" / "tornado.0001.vdb").string() + " --frame 2 --up z --res " +
                        std::to_string(W) + "x" + std::to_string(H) + " --samples 8 --background 0 --out " + png2 +
                        " --camera-json " + cam,
                    out),
              0)
        << out;
    EXPECT_NE(out.find("volumes tornado, deck, dust"), std::string::npos) << "every layer beside the funnel:\n" << out;
    ASSERT_TRUE(fs::exists(png2)) << out;
    const ImageF withDeck = readImageRGB(png2);
    double sumUnder = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            if (inside[size_t(y) * W + x])
                sumUnder += (withDeck.at(x, y, 0) + withDeck.at(x, y, 1) + withDeck.at(x, y, 2)) / 3;
    std::printf("blender render: the funnel's mean luminance %.3f under the deck (%.3f without)\n", sumUnder / nIn,
                meanIn);
    EXPECT_LT(sumUnder / nIn, 0.5 * meanIn) << "the deck, over the funnel, shadows it from the sun in Cycles";

    EXPECT_GT(meanIn, 5 * meanOut);
    fs::remove_all(dir);
}
