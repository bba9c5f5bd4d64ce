// Debris: particles orbit counter-clockwise (seen from +Y), rise, repeat per seed, and show up
// in renders and move between frames.
#include <gtest/gtest.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "render_test_util.h"
#include "tornado/render/render_sequence.h"

using namespace rtest;

namespace {

// Counter-clockwise seen from above (+Y): the angle atan2(-z, x) increases.
double ccwAngle(const Vec3f& p) { return std::atan2(-double(p.z), double(p.x)); }

double meanAngularStep(const DebrisSystem& before, const DebrisSystem& after) {
    double sum = 0;
    int n = 0;
    for (size_t i = 0; i < before.particles().size(); ++i) {
        if (!before.released(i)) continue;
        double d = ccwAngle(after.particles()[i].position) - ccwAngle(before.particles()[i].position);
        d = std::remainder(d, 2 * M_PI);
        sum += d;
        ++n;
    }
    return n ? sum / n : 0;
}

void checkOrbit(const WindFunction& wind, const char* what) {
    DebrisOptions o;
    o.count = 60;
    o.emitSeconds = 0.5;
    DebrisSystem sys(o, 7, {0, 0, 0}, 12.f, 3, 1);
    double maxY = 0;
    int ccwFrames = 0;
    for (int f = 0; f < 36; ++f) {
        const DebrisSystem before = sys;
        sys.advanceFrame(wind);
        if (f >= 12 && meanAngularStep(before, sys) > 0) ++ccwFrames;
        for (const DebrisParticle& p : sys.particles()) maxY = std::max(maxY, double(p.position.y));
    }
    EXPECT_EQ(ccwFrames, 24) << what << ": particles must orbit counter-clockwise seen from above";
    EXPECT_GT(maxY, 5.0) << what << ": particles must rise";
}

TEST(Debris, OrbitCounterClockwiseAndRiseInAnalyticWind) {
    checkOrbit([](const Vec3f& p) { return rankineWind(p, 0, 0, 10.f, 40.f, 25.f, 80.f); }, "analytic");
}

TEST(Debris, OrbitCounterClockwiseInTheCacheVelGrid) {
    const std::string dir = tempDir("debris_vel");
    writeGrids(dir + "/v.vdb", {fogSphere(3.f, {0, 10, 0}, 0.5f), vortexVel(50.f, 60.f, 1.f)});
    const VdbFrame vdb = loadVdbFrame(dir + "/v.vdb", "", "vel");
    ASSERT_TRUE(vdb.velocity.has_value());
    const VelocityField vel = *vdb.velocity;
    checkOrbit([vel](const Vec3f& p) { return vel(p); }, "vel grid");
}

TEST(Debris, RepeatableBySeed) {
    DebrisOptions o;
    o.count = 20;
    auto wind = [](const Vec3f& p) { return rankineWind(p, 0, 0, 10.f, 40.f, 25.f, 80.f); };
    DebrisSystem a(o, 3, {}, 10.f, 3, 1), b(o, 3, {}, 10.f, 3, 1), c(o, 4, {}, 10.f, 3, 1);
    for (int f = 0; f < 10; ++f) {
        a.advanceFrame(wind);
        b.advanceFrame(wind);
        c.advanceFrame(wind);
    }
    for (size_t i = 0; i < a.particles().size(); ++i) {
        EXPECT_EQ(a.particles()[i].position.x, b.particles()[i].position.x);
        EXPECT_EQ(a.particles()[i].position.y, b.particles()[i].position.y);
    }
    EXPECT_NE(a.particles()[0].position.x, c.particles()[0].position.x);
}

double quantile(std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0 : v[size_t(q * double(v.size() - 1))];
}

// The default scene's shot (its fit, 48 frames at 24 fps, the cache's vel grids, 150 debris):
// debris is lofted and flung out over the shot. It stays where it was released, on the ground
// (every particle below 0.2 m in every frame), when the vel grid covers only the density, the
// corner flow has no updraft near the ground, or particles start around the volume's box centre,
// mostly where no wind blows.
TEST(Debris, IsLoftedAndFlungOutOverTheDefaultScenesShot) {
    const std::string dir = tempDir("debris_shot");
    const std::string cmd = std::string(TORNADOVDB_EXE) + " -q cache --fit " + TORNADO_TEST_DATA_DIR +
                            "/default_fit.json --voxel-size 2 --out " + dir + " >/dev/null";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    RenderJob job;
    job.vdb = dir + "/tornado.####.vdb";
    job.out = dir + "/unused.####.exr";
    job.options.debris.count = 150;
    const std::vector<std::vector<DebrisParticle>> shot = simulateDebris(job);
    ASSERT_EQ(shot.size(), size_t(48));
    const DebrisSpawn spawn = debrisSpawn(loadVdbFrame(dir + "/tornado.0001.vdb", "", "").density, 0);
    struct Spread {
        double heightP50, heightP90, heightMax, aloft, distanceP90, distanceMax;
    };
    const auto spread = [&](const std::vector<DebrisParticle>& ps) {
        std::vector<double> h, d;
        int aloft = 0;
        for (const DebrisParticle& p : ps) {
            h.push_back(p.position.y);
            d.push_back(std::hypot(p.position.x - spawn.contact.x, p.position.z - spawn.contact.z));
            aloft += p.position.y > 5;
        }
        return Spread{quantile(h, 0.5), quantile(h, 0.9), quantile(h, 1), double(aloft) / double(ps.size()),
                      quantile(d, 0.9), quantile(d, 1)};
    };
    const Spread first = spread(shot.front()), last = spread(shot.back());
    std::printf("debris height p50/p90/max %.1f/%.1f/%.1f m -> %.1f/%.1f/%.1f m, aloft %.0f%% -> %.0f%%, "
                "distance p90/max %.1f/%.1f m -> %.1f/%.1f m (spawn radius %.1f m)\n",
                first.heightP50, first.heightP90, first.heightMax, last.heightP50, last.heightP90, last.heightMax,
                100 * first.aloft, 100 * last.aloft, first.distanceP90, first.distanceMax, last.distanceP90,
                last.distanceMax, spawn.radius);
    EXPECT_EQ(shot.back().size(), size_t(150));
    // Lofted: by the end a good part is well off the ground, some of it far up, higher than at
    // the start.
    EXPECT_GT(last.aloft, 0.3);
    EXPECT_GT(last.heightP90, 25);
    EXPECT_GT(last.heightMax, 50);
    EXPECT_GT(last.heightP90, first.heightP90 + 10);
    // Flung out: spread beyond where it was released, further as the shot goes on.
    EXPECT_GT(last.distanceMax, 1.5 * spawn.radius);
    EXPECT_GT(last.distanceP90, first.distanceP90 + 10);
}

// Reads one channel of an EXR as float.
std::vector<float> readChannel(const std::string& path, const std::string& name, int& w, int& h) {
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << path;
    const OIIO::ImageSpec& spec = in->spec();
    w = spec.width;
    h = spec.height;
    const int c = spec.channelindex(name);
    EXPECT_GE(c, 0) << name;
    std::vector<float> v(size_t(w) * h);
    in->read_image(0, 0, c, c + 1, OIIO::TypeDesc::FLOAT, v.data());
    return v;
}

// Debris pixels by screen angle about the image centre (y up), 64 bins, inner 6 px ignored.
std::vector<double> angleHistogram(const std::vector<float>& d, int w, int h) {
    std::vector<double> hist(64, 0.0);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const double dx = x + 0.5 - w / 2.0, dy = -(y + 0.5 - h / 2.0);
            if (d[size_t(y) * w + x] <= 0 || dx * dx + dy * dy < 36) continue;
            const double a = std::atan2(dy, dx) + M_PI;
            hist[size_t(std::min(63, int(a / (2 * M_PI) * 64)))] += 1;
        }
    return hist;
}

// The rotation (in bins, positive = counter-clockwise) that best maps histogram a onto b.
int bestShift(const std::vector<double>& a, const std::vector<double>& b) {
    int best = 0;
    double bestScore = -1;
    for (int s = -12; s <= 12; ++s) {
        double score = 0;
        for (int i = 0; i < 64; ++i) score += a[size_t(i)] * b[size_t((i + s + 64) % 64)];
        if (score > bestScore) { bestScore = score; best = s; }
    }
    return best;
}

// Renders dir/t.####.vdb (frames) to dir/OUT/t.####.exr: 60 debris, no ground, an orthographic
// camera straight down from above (image right = +X, image up = -Z, so CCW from above is CCW on
// screen), 8 fps so the rotation between frames spans several histogram bins.
RenderJob topDownDebrisJob(const std::string& dir, const std::string& frames, const std::string& out, int size,
                           float orthoWidth) {
    RenderJob job;
    job.vdb = dir + "/t.####.vdb";
    job.frames = frames;
    job.out = dir + "/" + out + "/t.####.exr";
    RenderOptions& o = job.options;
    o.width = size;
    o.height = size;
    o.samples = 1;
    o.debris.count = 60;
    o.debris.sizeMeters = 3;
    o.debris.spawnRadiusMeters = 15;
    o.debris.fps = 8;
    o.ground.enabled = false;
    o.camera.autoFrame = false;
    o.camera.projection = Projection::Orthographic;
    o.camera.position = {0, 200, 0};
    o.camera.lookAt = {0, 0, 0};
    o.camera.up = {0, 0, -1};
    o.camera.orthoWidthMeters = orthoWidth;
    return job;
}

TEST(Debris, PixelsAppearAndMoveCounterClockwiseBetweenFrames) {
    const std::string dir = tempDir("debris_render");
    for (int f = 1; f <= 3; ++f)
        writeGrids(dir + "/t.000" + std::to_string(f) + ".vdb", {fogSphere(2.f, {0, 30, 0}, 0.5f), vortexVel(50.f, 60.f, 1.f)});
    RenderJob job = topDownDebrisJob(dir, "1-3", "out", 96, 90);
    job.options.debris.emitSeconds = 0;
    job.options.debris.preRollSeconds = 0.5;
    const RenderReport r = renderSequence(job);
    ASSERT_EQ(r.outputs.size(), 3u);
    std::vector<std::vector<double>> hist;
    for (int f = 0; f < 3; ++f) {
        int w, h;
        const std::vector<float> d = readChannel(r.outputs[size_t(f)], "debris.R", w, h);
        size_t n = 0;
        for (float v : d) n += v > 0;
        EXPECT_GT(n, 50u) << "debris pixels in frame " << f + 1;
        hist.push_back(angleHistogram(d, w, h));
    }
    EXPECT_GT(bestShift(hist[0], hist[1]), 0) << "frames 1 -> 2 must rotate counter-clockwise";
    EXPECT_GT(bestShift(hist[1], hist[2]), 0) << "frames 2 -> 3 must rotate counter-clockwise";
}

// Seen from far (about 9 m a pixel), 3 m pieces drawn as simulated cover almost nothing; with
// debris.min_pixels each is scaled up to that many pixels as the camera sees it.
TEST(Debris, PiecesFarFromTheCameraAreDrawnAtLeastMinPixelsLong) {
    const std::string dir = tempDir("debris_far");
    writeGrids(dir + "/t.0001.vdb", {fogSphere(2.f, {0, 30, 0}, 0.5f), vortexVel(50.f, 60.f, 1.f)});
    const auto coverage = [&](double minPixels, const std::string& out) {
        RenderJob job = topDownDebrisJob(dir, "1", out, 96, 900);
        job.options.debris.spawnRadiusMeters = 150;
        job.options.debris.minPixels = minPixels;
        const RenderReport r = renderSequence(job);
        int w, h;
        const std::vector<float> d = readChannel(r.outputs.at(0), "debris.R", w, h);
        size_t n = 0;
        for (float v : d) n += v > 0;
        return n;
    };
    const size_t asSimulated = coverage(0, "plain"), shown = coverage(3, "shown");
    EXPECT_LT(asSimulated, 40u) << "sub-pixel pieces";
    EXPECT_GT(shown, 3 * std::max<size_t>(asSimulated, 10)) << "pieces at least 3 pixels long";
}

}  // namespace

// Farm chunks and strided renders: the debris starts at the sequence's first frame and each step
// uses the previous frame's wind, so frame 4 rendered alone, as part of 3-4 or of 1-4x3 equals
// frame 4 of one uninterrupted 1-4 render, even though the wind changes from frame to frame.
TEST(Debris, ChunkedAndStridedRendersMatchTheUninterruptedOne) {
    const std::string dir = tempDir("debris_chunks");
    for (int f = 1; f <= 4; ++f)  // a vortex that strengthens each frame
        writeGrids(dir + "/t.000" + std::to_string(f) + ".vdb",
                   {fogSphere(2.f, {0, 30, 0}, 0.5f), vortexVel(40.f + 5.f * float(f), 60.f, 1.f)});
    auto render = [&](const std::string& frames, const std::string& out) {
        renderSequence(topDownDebrisJob(dir, frames, out, 64, 120));
        int w = 0, h = 0;
        return readChannel(dir + "/" + out + "/t.0004.exr", "debris.R", w, h);
    };
    const std::vector<float> whole = render("1-4", "whole");
    double lit = 0;
    for (float v : whole) lit += v > 0;
    ASSERT_GT(lit, 20) << "debris must be visible in frame 4";
    EXPECT_TRUE(render("3-4", "chunk") == whole) << "chunk 3-4";
    EXPECT_TRUE(render("4", "alone") == whole) << "frame 4 alone";
    EXPECT_TRUE(render("1-4x3", "strided") == whole) << "frames 1 and 4";
}
