#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <tuple>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/mask_rows.h"
#include "tornado/footage/footage.h"
#include "tornado/segment/morphology.h"
#include "tornado/segment/segmenter.h"
#include "tornado/synth/synth_clip.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {

fs::path tempDir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("tornadovdb_segment_" + name + "_" + std::to_string(getpid()));
    fs::remove_all(d);
    return d;
}

std::vector<double> gaussianHistogram(double c0, double s0, double w0, double c1, double s1, double w1) {
    std::vector<double> h(256);
    for (int i = 0; i < 256; ++i)
        h[size_t(i)] = w0 * std::exp(-0.5 * std::pow((i - c0) / s0, 2)) + w1 * std::exp(-0.5 * std::pow((i - c1) / s1, 2));
    return h;
}

// Sky brightening towards the bottom, with noise: no funnel, no cloud, no ground.
ImageF skyGradient(int w, int h) {
    ImageF img(w, h, 3);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float n = 0.01f * float(((x * 7919 + y * 104729) % 17) - 8) / 8.f;
            const float v = 0.55f + 0.35f * float(y) / float(h) + n;
            img.at(x, y, 0) = v, img.at(x, y, 1) = v, img.at(x, y, 2) = std::min(1.f, v + 0.08f);
        }
    return img;
}

// A synthetic clip's options: its size, length and seed (the rest as SynthOptions' defaults).
SynthOptions synthClip(int width, int height, int frames, uint64_t seed) {
    SynthOptions so;
    so.width = width;
    so.height = height;
    so.frames = frames;
    so.seed = seed;
    return so;
}

Segmenter calibratedOnSynth(const SynthOptions& so, SegmentOptions opts, std::vector<SynthFrame>& frames) {
    std::vector<ImageF> samples;
    std::vector<int> numbers;
    for (int f = 1; f <= so.frames; ++f) {
        frames.push_back(renderSynthFrame(so, f));
        if ((f - 1) % 4 == 0) samples.push_back(frames.back().image), numbers.push_back(f);
    }
    Segmenter seg(opts);
    seg.calibrate(samples, numbers);
    return seg;
}

}  // namespace

TEST(Otsu, BimodalHistogramSplitsAtTheValley) {
    // Equal modes at bins 60 and 190: the optimum lies halfway, bin boundary 125..126.
    const double t = otsuThreshold(gaussianHistogram(60, 10, 1, 190, 10, 1));
    EXPECT_NEAR(t, 126.0 / 256.0, 1.5 / 256.0);
    // A small dark object (10 % of the pixels) still lands between the modes.
    const double small = otsuThreshold(gaussianHistogram(50, 8, 0.1, 200, 12, 1));
    EXPECT_GT(small, 70.0 / 256.0);
    EXPECT_LT(small, 170.0 / 256.0);
    // Bins are returned in [0,1] units: a two-bin histogram splits at their shared edge.
    std::vector<double> two(256, 0.0);
    two[10] = 5, two[200] = 5;
    const double t2 = otsuThreshold(two);
    EXPECT_GT(t2, 10.0 / 256.0);
    EXPECT_LE(t2, 200.0 / 256.0);
}

TEST(Morphology, OpenRemovesSpecksCloseFillsGapsFillHolesFills) {
    Mask m(40, 40, 1, 0);
    for (int y = 10; y < 30; ++y)
        for (int x = 10; x < 30; ++x) m.at(x, y) = 255;
    m.at(2, 2) = 255;          // speck
    m.at(25, 25) = 0;          // hole
    for (int y = 10; y < 30; ++y) m.at(19, y) = y == 15 ? 255 : 0;  // 1-px slit, bridged once
    const Mask opened = open(m, 1);
    EXPECT_EQ(opened.at(2, 2), 0);
    EXPECT_EQ(opened.at(12, 12), 255);
    const Mask closed = close(m, 1);
    EXPECT_EQ(closed.at(19, 25), 255);
    const Mask filled = fillHoles(m);
    EXPECT_EQ(filled.at(25, 25), 255);
    EXPECT_EQ(filled.at(19, 20), 0);  // the slit is open to the outside: not a hole
    EXPECT_EQ(filled.at(0, 0), 0);
    const Components cc = labelComponents(m);
    ASSERT_EQ(cc.components.size(), 2u);  // the speck and the (slit but bridged) square
    EXPECT_EQ(cc.components[0].area, 1u);
}

namespace bruteforce {

// Morphology straight from the definitions, pixel by pixel, to check the fast versions against.
bool inDisk(int dx, int dy, int r) {
    return std::abs(dy) <= r && std::abs(dx) <= int(std::floor(std::sqrt((r + 0.5) * (r + 0.5) - dy * dy)));
}

// Dilation (any pixel of the disk set) or erosion (all set); pixels beyond the image count as
// `outside` (0 or 255).
Mask diskOp(const Mask& m, int r, bool dilation, uint8_t outside) {
    Mask out(m.width(), m.height(), 1, 0);
    for (int y = 0; y < m.height(); ++y)
        for (int x = 0; x < m.width(); ++x) {
            bool any = false, all = true;
            for (int dy = -r; dy <= r; ++dy)
                for (int dx = -r; dx <= r; ++dx) {
                    if (!inDisk(dx, dy, r)) continue;
                    const bool set = m.inside(x + dx, y + dy) ? m.at(x + dx, y + dy) != 0 : outside != 0;
                    any |= set, all &= set;
                }
            out.at(x, y) = (dilation ? any : all) ? 255 : 0;
        }
    return out;
}

Mask fillHoles(const Mask& m) {
    const int w = m.width(), h = m.height();
    Mask out(w, h, 1, 255);
    std::vector<std::pair<int, int>> todo;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            if ((x == 0 || y == 0 || x == w - 1 || y == h - 1) && !m.at(x, y)) todo.push_back({x, y});
    while (!todo.empty()) {
        const auto [x, y] = todo.back();
        todo.pop_back();
        if (!m.inside(x, y) || m.at(x, y) || !out.at(x, y)) continue;
        out.at(x, y) = 0;
        todo.push_back({x - 1, y}), todo.push_back({x + 1, y}), todo.push_back({x, y - 1}), todo.push_back({x, y + 1});
    }
    return out;
}

// 8-connected labels numbered in raster order of each component's first pixel.
std::vector<int> labels(const Mask& m, std::vector<Component>& comps) {
    std::vector<int> l(m.pixelCount(), 0);
    for (int y = 0; y < m.height(); ++y)
        for (int x = 0; x < m.width(); ++x) {
            if (!m.at(x, y) || l[size_t(y * m.width() + x)]) continue;
            Component c;
            c.label = int(comps.size()) + 1;
            c.x0 = c.x1 = x, c.y0 = c.y1 = y;
            std::vector<std::pair<int, int>> todo{{x, y}};
            l[size_t(y * m.width() + x)] = c.label;
            while (!todo.empty()) {
                const auto [px, py] = todo.back();
                todo.pop_back();
                ++c.area;
                c.x0 = std::min(c.x0, px), c.x1 = std::max(c.x1, px), c.y0 = std::min(c.y0, py), c.y1 = std::max(c.y1, py);
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int nx = px + dx, ny = py + dy;
                        if (!m.inside(nx, ny) || !m.at(nx, ny) || l[size_t(ny * m.width() + nx)]) continue;
                        l[size_t(ny * m.width() + nx)] = c.label;
                        todo.push_back({nx, ny});
                    }
            }
            comps.push_back(c);
        }
    return l;
}

// Random blobs (rectangles and disks, some cut out again) and specks; values other than 255
// included, since any non-zero byte is inside.
Mask randomMask(int w, int h, unsigned seed, double specks) {
    std::mt19937 rng(seed);
    Mask m(w, h, 1, 0);
    std::uniform_int_distribution<int> px(-3, w + 2), py(-3, h + 2), size(0, std::max(2, std::min(w, h) / 2));
    for (int shape = 0; shape < 12; ++shape) {
        const int cx = px(rng), cy = py(rng), s = size(rng);
        const uint8_t v = shape % 4 == 3 ? 0 : uint8_t(1 + rng() % 255);
        const bool disk = rng() % 2;
        for (int y = cy - s; y <= cy + s; ++y)
            for (int x = cx - s; x <= cx + s; ++x)
                if (m.inside(x, y) && (!disk || (x - cx) * (x - cx) + (y - cy) * (y - cy) <= s * s)) m.at(x, y) = v;
    }
    std::bernoulli_distribution speck(specks);
    for (uint8_t& v : m.data())
        if (speck(rng)) v = v ? 0 : 200;
    return m;
}

}  // namespace bruteforce

TEST(Morphology, FastOperationsEqualTheirDefinitions) {
    // Sizes from a single pixel to odd rectangles wider than a 64-bit word; radii up to and past
    // the image's size; sparse and dense masks.
    const std::vector<std::array<int, 2>> sizes = {{1, 1}, {1, 9}, {9, 1}, {7, 5}, {17, 3}, {64, 48}, {133, 71}};
    int cases = 0;
    for (const auto& [w, h] : sizes)
        for (unsigned seed = 1; seed <= 3; ++seed) {
            const Mask m = bruteforce::randomMask(w, h, seed * 7919u + unsigned(w * h), seed == 3 ? 0.3 : 0.02);
            for (int r = 0; r <= 7; ++r) {
                const Mask d = bruteforce::diskOp(m, r, true, 0);
                const Mask e = bruteforce::diskOp(m, r, false, 0);
                ASSERT_EQ(dilate(m, r), d) << w << "x" << h << " seed " << seed << " r " << r;
                ASSERT_EQ(erode(m, r), e) << w << "x" << h << " seed " << seed << " r " << r;
                ASSERT_EQ(open(m, r), bruteforce::diskOp(e, r, true, 0)) << w << "x" << h << " r " << r;
                ASSERT_EQ(close(m, r), bruteforce::diskOp(d, r, false, 255)) << w << "x" << h << " r " << r;
                ++cases;
            }
            ASSERT_EQ(fillHoles(m), bruteforce::fillHoles(m)) << w << "x" << h << " seed " << seed;
            std::vector<Component> expected;
            const std::vector<int> labels = bruteforce::labels(m, expected);
            const Components cc = labelComponents(m);
            ASSERT_EQ(cc.labels, labels) << w << "x" << h << " seed " << seed;
            ASSERT_EQ(cc.components.size(), expected.size());
            for (size_t i = 0; i < expected.size(); ++i) {
                EXPECT_EQ(cc.components[i].label, expected[i].label);
                EXPECT_EQ(cc.components[i].area, expected[i].area);
                EXPECT_EQ(std::make_tuple(cc.components[i].x0, cc.components[i].y0, cc.components[i].x1, cc.components[i].y1),
                          std::make_tuple(expected[i].x0, expected[i].y0, expected[i].x1, expected[i].y1));
            }
            // The runs cover exactly the labelled pixels, with their labels, in raster order.
            std::vector<int> fromRuns(m.pixelCount(), 0);
            for (size_t i = 0; i < cc.runs.size(); ++i) {
                const ComponentRun& run = cc.runs[i];
                if (i) {
                    EXPECT_LT(std::make_pair(cc.runs[i - 1].y, cc.runs[i - 1].x1), std::make_pair(run.y, run.x0));
                }
                for (int x = run.x0; x <= run.x1; ++x) fromRuns[size_t(run.y * w + x)] = run.label;
            }
            EXPECT_EQ(fromRuns, labels);
            if (!expected.empty()) {
                const Mask one = componentMask(cc, {expected.back().label});
                size_t area = 0;
                for (size_t i = 0; i < labels.size(); ++i) {
                    EXPECT_EQ(one.data()[i] != 0, labels[i] == expected.back().label);
                    area += one.data()[i] != 0;
                }
                EXPECT_EQ(area, expected.back().area);
                EXPECT_EQ(maskArea(one), area);
            }
        }
    EXPECT_EQ(cases, int(sizes.size()) * 3 * 8);
}

TEST(Segmenter, SynthFramesMatchTruthOnEveryFrame) {
    SynthOptions so;
    so.frames = 24;
    so.seed = 3;
    std::vector<SynthFrame> frames;
    Segmenter seg = calibratedOnSynth(so, {}, frames);
    EXPECT_FALSE(seg.report().manualThreshold);
    for (const SynthFrame& fr : frames) {
        SegmentFrameInfo info;
        const Mask m = seg.segment(fr.image, fr.info.frame, &info);
        const double iou = maskIoU(m, fr.truth);
        EXPECT_GE(iou, 0.95) << "frame " << fr.info.frame;
        EXPECT_FALSE(info.noFunnel);
        EXPECT_NEAR(info.groundRow, fr.info.groundRow, 3.0) << "frame " << fr.info.frame;
        EXPECT_NEAR(info.cloudBaseRow, fr.info.cloudBaseRow, 4.0) << "frame " << fr.info.frame;
        std::printf("synth frame %d IoU %.4f\n", fr.info.frame, iou);
    }
}

TEST(Segmenter, BrightPolarityOnInvertedFrames) {
    SynthOptions so;
    so.frames = 6;
    so.seed = 5;
    std::vector<ImageF> inverted;
    std::vector<SynthFrame> frames;
    for (int f = 1; f <= so.frames; ++f) {
        frames.push_back(renderSynthFrame(so, f));
        ImageF inv = frames.back().image;
        for (float& v : inv.data()) v = 1.f - v;
        inverted.push_back(inv);
    }
    SegmentOptions bright;
    bright.polarity = Polarity::Bright;
    Segmenter seg(bright);
    seg.calibrate(inverted, {1, 2, 3, 4, 5, 6});
    SegmentOptions darkOpts;
    darkOpts.polarity = Polarity::Dark;
    Segmenter wrong(darkOpts);
    wrong.calibrate(inverted, {1, 2, 3, 4, 5, 6});
    // The default (auto) finds the bright side by itself: the same silhouettes as asking for it.
    Segmenter chosen{SegmentOptions{}};
    chosen.calibrate(inverted, {1, 2, 3, 4, 5, 6});
    EXPECT_EQ(chosen.report().polarity, Polarity::Bright);
    for (size_t i = 0; i < frames.size(); ++i) {
        const Mask m = seg.segment(inverted[i], int(i) + 1);
        EXPECT_GE(maskIoU(m, frames[i].truth), 0.95) << "frame " << i + 1;
        EXPECT_EQ(chosen.segment(inverted[i], int(i) + 1).data(), m.data()) << "frame " << i + 1;
        // With the wrong polarity the (now dark) sky is not a funnel: the result must be poor.
        EXPECT_LT(maskIoU(wrong.segment(inverted[i], int(i) + 1), frames[i].truth), 0.5) << "frame " << i + 1;
    }
}

TEST(Segmenter, ManualThresholdIsHonoured) {
    SynthOptions so;
    so.frames = 4;
    SegmentOptions manual;
    manual.threshold = 0.1;  // darker than the funnel (~0.3): nothing can be classified as funnel
    std::vector<SynthFrame> frames;
    Segmenter seg = calibratedOnSynth(so, manual, frames);
    EXPECT_TRUE(seg.report().manualThreshold);
    EXPECT_DOUBLE_EQ(seg.report().threshold, 0.1);
    SegmentFrameInfo info;
    const Mask m = seg.segment(frames[0].image, 1, &info);
    EXPECT_DOUBLE_EQ(info.threshold, 0.1);
    EXPECT_TRUE(info.noFunnel);
    EXPECT_EQ(maskArea(m), 0u);
    // A sensible manual value segments well and is still reported as given.
    SegmentOptions ok;
    ok.threshold = 0.45;
    std::vector<SynthFrame> frames2;
    Segmenter seg2 = calibratedOnSynth(so, ok, frames2);
    EXPECT_GE(maskIoU(seg2.segment(frames2[0].image, 1, &info), frames2[0].truth), 0.95);
    EXPECT_DOUBLE_EQ(info.threshold, 0.45);
    SegmentOptions outOfRange;
    outOfRange.threshold = 1.5;
    EXPECT_THROW(Segmenter{outOfRange}, UsageError);
}

TEST(Segmenter, SkyWithoutFunnelIsFlaggedNotCrashing) {
    const ImageF sky = skyGradient(320, 200);
    // Calibrated on the sky alone (Otsu then splits the gradient itself) ...
    Segmenter alone{SegmentOptions{}};
    alone.calibrate({sky}, {1});
    SegmentFrameInfo info;
    Mask m = alone.segment(sky, 1, &info);
    EXPECT_TRUE(info.noFunnel);
    EXPECT_EQ(maskArea(m), 0u);
    EXPECT_EQ(m.width(), 320);
    // ... and after frames with a funnel (temporal prior present).
    SynthOptions so;
    so.width = 320, so.height = 200, so.frames = 4;
    std::vector<SynthFrame> frames;
    Segmenter seg = calibratedOnSynth(so, {}, frames);
    EXPECT_FALSE((seg.segment(frames[0].image, 1, &info), info.noFunnel));
    m = seg.segment(sky, 2, &info);
    EXPECT_TRUE(info.noFunnel);
    EXPECT_EQ(maskArea(m), 0u);
    // An empty frame too.
    m = seg.segment(ImageF(), 3, &info);
    EXPECT_TRUE(info.noFunnel);
}

TEST(Segmenter, CloudAndGroundWithoutFunnelIsNoFunnel) {
    // A synthetic frame with its funnel painted over by the sky just beside it.
    SynthOptions so;
    const SynthFrame fr = renderSynthFrame(so, 1);
    ImageF img = fr.image;
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x)
            if (fr.truth.at(x, y))
                for (int c = 0; c < 3; ++c) img.at(x, y, c) = img.at(std::min(img.width() - 1, x + 150), y, c);
    Segmenter seg{SegmentOptions{}};
    seg.calibrate({fr.image}, {1});
    SegmentFrameInfo info;
    const Mask m = seg.segment(img, 1, &info);
    EXPECT_TRUE(info.noFunnel) << "area " << info.area;
    EXPECT_EQ(maskArea(m), 0u);
    EXPECT_NEAR(info.groundRow, fr.info.groundRow, 3.0);
}

TEST(Segmenter, IdenticalForOneAndManyThreads) {
    SynthOptions so;
    so.frames = 3;
    auto run = [&](int threads) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
        std::vector<SynthFrame> frames;
        Segmenter seg = calibratedOnSynth(so, {}, frames);
        std::vector<Mask> out;
        for (const SynthFrame& f : frames) out.push_back(seg.segment(f.image, f.info.frame));
        return out;
    };
    const auto one = run(1), many = run(4);
    ASSERT_EQ(one.size(), many.size());
    for (size_t i = 0; i < one.size(); ++i) EXPECT_TRUE(one[i] == many[i]) << "frame " << i + 1;
}

TEST(Segmenter, CompressedClipThroughFootageMatchesTruth) {
    const fs::path dir = tempDir("clip");
    SynthOptions so;
    so.frames = 24;
    so.seed = 11;
    const SynthOutputs outs = writeSynthClip((dir / "synth").string(), so);
    FootageOptions fo;
    fo.workingWidth = 0;
    fo.frames = "3-24";  // numbering stays the source's
    Footage footage(outs.clip, fo);
    const SegmentResult r = segmentFootage(footage, SegmentOptions{});
    ASSERT_EQ(r.frames.size(), 22u);
    EXPECT_EQ(r.frames.front(), 3);
    for (size_t i = 0; i < r.frames.size(); ++i) {
        const Mask truth = readMask(framePath(outs.truthDir, "silhouette", r.frames[i], "png"));
        const double iou = maskIoU(r.masks[i], truth);
        EXPECT_GE(iou, 0.95) << "frame " << r.frames[i];
        std::printf("mp4 frame %d IoU %.4f\n", r.frames[i], iou);
    }
    // A decoder that is not drained at the end of the stream repeats the last decoded frame: that
    // is a footage bug, not a segmentation one; say so when it happens.
    const ImageF last = footage.read(24), before = footage.read(23);
    EXPECT_FALSE(last == before) << "Footage returned identical pixels for frames 23 and 24 of " << outs.clip
                                 << " (decoder not drained at end of stream?)";
    // Outputs: silhouettes named by source frame, report and histogram.
    const fs::path out = dir / "seg";
    writeSegmentOutputs(out.string(), r);
    EXPECT_TRUE(fs::exists(out / "silhouette.0003.png"));
    EXPECT_TRUE(fs::exists(out / "silhouette.0024.png"));
    EXPECT_FALSE(fs::exists(out / "silhouette.0001.png"));
    EXPECT_TRUE(fs::exists(out / "histogram.png"));
    const auto j = nlohmann::json::parse(readTextFile((out / "segment_report.json").string()));
    EXPECT_EQ(j["threshold_method"], "otsu");
    EXPECT_NEAR(j["threshold"].get<double>(), r.report.threshold, 1e-12);
    EXPECT_EQ(j["frames"].size(), 22u);
    EXPECT_EQ(j["frames"][0]["frame"], 3);
    EXPECT_FALSE(j["frames"][0]["no_funnel"].get<bool>());
    EXPECT_GT(j["frames"][0]["area"].get<int>(), 1000);
    EXPECT_EQ(j["histogram"].size(), 256u);
    EXPECT_EQ(readMask((out / "silhouette.0003.png").string()), r.masks[0]);
    fs::remove_all(dir);
}

// segmentFootage decodes once and holds frames until its calibration frames have come; the
// result is the one of calibrating on those frames and then segmenting every frame in order
// (what it did when it read the clip twice), and a hold too small for the selection calibrates
// on its first frames.
TEST(Segmenter, OneDecodingPassEqualsCalibratingThenSegmenting) {
    const fs::path dir = tempDir("onepass");
    const SynthOutputs outs = writeSynthClip((dir / "synth").string(), synthClip(160, 120, 14, 5));
    for (size_t holdFrames : {size_t(1000), size_t(5)}) {
        FootageOptions fo;
        fo.frames = "2-13";
        fo.workingWidth = 0;
        Footage footage(outs.clip, fo);
        SegmentOptions opts;
        opts.histogramFrames = 4;
        opts.calibrationHoldBytes = holdFrames * size_t(160 * 120) * (sizeof(float) + 3);
        // The loop against calibrate-then-segment alone: the overlay found over the held frames
        // (which the one-by-one segmenter has not) is tested in tests/cli/overlay_test.cpp.
        opts.overlay.enabled = false;
        std::vector<int> frames;
        std::vector<Mask> masks;
        std::vector<Image<uint8_t>> displays;
        const SegmentReport report = segmentFootage(
            footage, opts,
            [&](SegmentedFrame&& f) {
                frames.push_back(f.frame);
                masks.push_back(std::move(f.mask));
                displays.push_back(std::move(f.display));
            },
            true);
        ASSERT_EQ(frames, footage.frameNumbers());
        const std::vector<int> expectedSamples =
            holdFrames == 1000 ? std::vector<int>{2, 5, 9, 13} : std::vector<int>{2, 3, 4, 6};
        EXPECT_EQ(report.histogramFrames, expectedSamples) << "hold " << holdFrames;
        Segmenter reference(opts);
        std::vector<ImageF> sampleImages;
        for (int f : report.histogramFrames) sampleImages.push_back(footage.read(f));
        reference.calibrate(sampleImages, report.histogramFrames);
        EXPECT_EQ(report.threshold, reference.report().threshold);
        for (size_t i = 0; i < frames.size(); ++i) {
            const ImageF rgb = footage.read(frames[i]);
            EXPECT_TRUE(masks[i] == reference.segment(rgb, frames[i])) << "frame " << frames[i] << ", hold " << holdFrames;
            // The 8-bit frame handed on for pictures is the working frame rounded.
            ASSERT_EQ(displays[i].width(), 160);
            EXPECT_EQ(displays[i].at(80, 60, 1), uint8_t(std::lround(std::clamp(rgb.at(80, 60, 1), 0.f, 1.f) * 255.f)));
        }
        EXPECT_EQ(report.frames.size(), frames.size());
    }
    fs::remove_all(dir);
}

// The real clip: the funnel is kept, the dark wall cloud and the dark ground are not.
TEST(Segmenter, RealConeClipMatchesReferenceMasks) {
    const std::string clip = TORNADO_SHARED_DIR "/footage/cone_static_1080p.mp4";
    if (!fs::exists(clip)) GTEST_SKIP() << "real footage not available: " << clip;
    FootageOptions fo;
    fo.frames = "1,120,240,360";
    Footage footage(clip, fo);
    ASSERT_EQ(footage.width(), 480);
    ASSERT_EQ(footage.height(), 270);
    SegmentOptions so;
    so.histogramFrames = 4;
    const SegmentResult r = segmentFootage(footage, so);
    ASSERT_EQ(r.frames.size(), 4u);
    for (size_t i = 0; i < r.frames.size(); ++i) {
        const int f = r.frames[i];
        const SegmentFrameInfo& info = r.report.frames[i];
        const Mask ref = readMask(framePath(TORNADO_TEST_DATA_DIR "/cone_static", "silhouette", f, "png"));
        const double iou = maskIoU(r.masks[i], ref);
        // The reference silhouettes are an earlier segmenter's, whose top takes in the lowering
        // above the funnel (the hand masks, SegmentEval.*, are the truth): close to them, not equal.
        EXPECT_GE(iou, 0.75) << "frame " << f;
        std::printf("cone frame %d IoU %.4f ground row %.1f cloud base row %.1f area %zu\n", f, iou,
                    info.groundRow, info.cloudBaseRow, info.area);
        EXPECT_FALSE(info.noFunnel) << "frame " << f;
        // Horizon measured on the frames (luminance down columns x = 225..285 beside the funnel's
        // foot): sky ~0.4-0.56 down to row 178, ground ~0.17 from row 180, the mid level crossed
        // at the centre of row 179, i.e. an edge at 179.5 in continuous coordinates. (The
        // horizon tilts from ~183 at the left edge to ~177 at the right.)
        EXPECT_NEAR(info.groundRow, 179.5, 2.0) << "frame " << f;
        // The wall cloud covers every column down to row 80 and more; the horizon edge, measured
        // as above at x = 50..420, runs from ~184 at the left to ~177.5 at the right. Neither
        // the cloud nor the ground (beyond 2 px of soft edge and dust at the foot) may be
        // marked, and the mask must not spread sideways along them (the funnel spans x ~ 200..330
        // over the clip).
        size_t inCloud = 0, inGround = 0, total = 0;
        int x0 = 480, x1 = -1;
        for (int y = 0; y < 270; ++y)
            for (int x = 0; x < 480; ++x) {
                if (!r.masks[i].at(x, y)) continue;
                ++total;
                inCloud += y < 80;
                inGround += y + 0.5 > 184.0 - 0.0155 * x + 2.0;
                x0 = std::min(x0, x), x1 = std::max(x1, x);
            }
        EXPECT_GT(total, 1500u) << "frame " << f;
        EXPECT_EQ(inCloud, 0u) << "frame " << f;
        EXPECT_EQ(inGround, 0u) << "frame " << f;
        EXPECT_GT(x0, 180) << "frame " << f;
        EXPECT_LT(x1, 350) << "frame " << f;
        // The funnel's tip (on the ground) and its column are inside; sky beside it is not.
        EXPECT_LT(info.cloudBaseRow, 110) << "frame " << f;
        EXPECT_GT(info.cloudBaseRow, 80) << "frame " << f;
    }
}

namespace {

// The synthetic clip whose funnel goes on up into a lighter cloud band above the cloud base
// (synth's funnel_in_cloud, 4 % of the height: 14 rows at 360): the truth includes the funnel
// inside the band, up to where it fades.
SynthOptions inCloudClip(int frames) {
    SynthOptions so;
    so.frames = frames;
    so.seed = 3;
    so.funnelInCloud = 0.04;
    return so;
}

// The mask's top row (-1 when empty).
int topRowOf(const Mask& m) {
    for (int y = 0; y < m.height(); ++y)
        for (int x = 0; x < m.width(); ++x)
            if (m.at(x, y)) return y;
    return -1;
}

}  // namespace

// Issue 24: a funnel under a lowering that hangs lower on one side, with a dark band along the
// horizon beside its foot (the cone clip's two faults, drawn): the top is the first row where the
// sky bounds the funnel on both sides, not a line tilted across the lowering, and the foot stops
// at the ground instead of spreading along the band.
namespace {
struct LoweringFrame {
    ImageF image;
    Mask truth;
};
LoweringFrame loweringAndBand() {
    const int w = 240, h = 160;
    LoweringFrame f{ImageF(w, h, 3), Mask(w, h, 1, 0)};
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const double halfWidth = 20 - 15 * (y - 40) / 90.0;  // 20 px at row 40 .. 5 at row 130
            const bool funnel = y >= 40 && y < 130 && std::abs(x + 0.5 - 120) < halfWidth;
            float v = 0.70f + 0.1f * float(y) / float(h) + 0.01f * float(((x * 7919 + y * 104729) % 17) - 8) / 8.f;
            if (y >= 130) v = 0.15f;                                          // ground
            else if (y < 40 || (x < 110 && y < 55 && !funnel)) v = 0.25f;     // cloud base, lowering at the left
            else if (funnel) v = 0.20f;
            else if (y >= 124 && x >= 120 && x < 200) v = 0.28f;              // the band along the horizon
            for (int c = 0; c < 3; ++c) f.image.at(x, y, c) = v;
            f.truth.at(x, y) = funnel && y >= 55 ? 255 : 0;
        }
    return f;
}
}  // namespace

TEST(Segmenter, TopWhereTheSkyBoundsBothSidesFootNotAlongAHorizonBand) {
    const LoweringFrame f = loweringAndBand();
    Segmenter seg{SegmentOptions{}};
    seg.calibrate({f.image}, {1});
    SegmentFrameInfo info;
    const Mask m = seg.segment(f.image, 1, &info);
    const MaskRows ours = maskRows(m), truth = maskRows(f.truth);
    const double iou = maskIoU(m, f.truth);
    std::printf("lowering and band: IoU %.4f top %d (truth %d) foot %d (truth %d) confidence %.3f\n", iou, ours.top,
                truth.top, ours.foot, truth.foot, info.confidence);
    EXPECT_GE(iou, 0.95);
    EXPECT_NEAR(ours.top, truth.top, 1);
    EXPECT_NEAR(ours.foot, truth.foot, 1);
    size_t inBand = 0, inLowering = 0;
    for (int y = 0; y < m.height(); ++y)
        for (int x = 0; x < m.width(); ++x) {
            inBand += m.at(x, y) && y >= 120 && x >= 132;
            inLowering += m.at(x, y) && y < 55;
        }
    EXPECT_EQ(inBand, 0u);
    EXPECT_EQ(inLowering, 0u);
    EXPECT_GT(info.confidence, 0.8);
}

// Item 3 of issue 13: where the funnel stays darker than the cloud it enters, the silhouette
// follows it up into the cloud band and stops where it fades: against the truth, which includes
// that part, it scores well above stopping at the cloud base (docs/benchmarks.md).
TEST(Segmenter, FollowsTheDarkerFunnelUpIntoTheCloudBand) {
    const SynthOptions so = inCloudClip(24);
    std::vector<SynthFrame> frames;
    SegmentOptions stopAtBase;
    stopAtBase.followIntoCloud = false;
    Segmenter seg = calibratedOnSynth(so, {}, frames);
    std::vector<SynthFrame> unused;
    Segmenter before = calibratedOnSynth(so, stopAtBase, unused);
    double sum = 0, sumBefore = 0;
    for (const SynthFrame& fr : frames) {
        SegmentFrameInfo info, infoBefore;
        const Mask m = seg.segment(fr.image, fr.info.frame, &info);
        const Mask atBase = before.segment(fr.image, fr.info.frame, &infoBefore);
        const double iou = maskIoU(m, fr.truth), iouBefore = maskIoU(atBase, fr.truth);
        sum += iou, sumBefore += iouBefore;
        EXPECT_GE(iou, 0.95) << "frame " << fr.info.frame;
        EXPECT_FALSE(info.noFunnel);
        // The walk went up the band and stopped where the funnel fades (the truth's top row is the
        // first whose centre lies below the fade row).
        const int truthTop = topRowOf(fr.truth);
        EXPECT_NEAR(topRowOf(m), truthTop, 1.0) << "frame " << fr.info.frame;
        EXPECT_EQ(infoBefore.inCloudRows, 0);
        // Without following, the top is where the sky stops bounding the funnel: up to a few rows
        // under the cloud-base row, where the base's soft edge begins.
        EXPECT_NEAR(info.inCloudRows, topRowOf(atBase) - truthTop, 6.0) << "frame " << fr.info.frame;
        // Away from the cloud base next to nothing changed (pixels were added above the per-column
        // cloud-base row or in its soft edge; below it only the sky model fitted around the
        // larger funnel moves an edge pixel here and there), and the cloud base is still where it is.
        const std::vector<double>& cloudRows = seg.cloudBaseRows();
        size_t changedBelow = 0;
        for (int y = 0; y < m.height(); ++y)
            for (int x = 0; x < m.width(); ++x)
                if (m.at(x, y) != atBase.at(x, y) && !(m.at(x, y) && y + 0.5 <= cloudRows[size_t(x)] + 4.0)) ++changedBelow;
        EXPECT_LE(double(changedBelow), 0.01 * double(maskArea(fr.truth))) << "frame " << fr.info.frame;
        EXPECT_NEAR(info.cloudBaseRow, fr.info.cloudBaseRow, 4.0) << "frame " << fr.info.frame;
        std::printf("in-cloud frame %d IoU %.4f (stopping at the cloud base %.4f), %d rows in the cloud\n",
                    fr.info.frame, iou, iouBefore, info.inCloudRows);
    }
    const double mean = sum / double(frames.size()), meanBefore = sumBefore / double(frames.size());
    std::printf("in-cloud mean IoU %.4f, stopping at the cloud base %.4f\n", mean, meanBefore);
    EXPECT_GE(mean, 0.97);
    EXPECT_LE(meanBefore, 0.87);  // the case is built as the issue describes it
}

// Where the cloud above the base is as dark as the funnel, nothing is followed: the silhouette
// is the one that stops at the cloud base, bit for bit.
TEST(Segmenter, DoesNotFollowAFunnelTheCloudDoesNotSetOff) {
    const SynthOptions so = inCloudClip(4);
    std::vector<SynthFrame> frames;
    Segmenter seg = calibratedOnSynth(so, {}, frames);
    SegmentOptions stopAtBase;
    stopAtBase.followIntoCloud = false;
    Segmenter before(stopAtBase);
    before.calibrate({frames[0].image}, {1});
    seg.calibrate({frames[0].image}, {1});
    for (SynthFrame& fr : frames) {
        // The cloud (to 2 rows past its per-column base) painted the funnel's own grey, with a
        // grain: no contrast left.
        Segmenter probe{SegmentOptions{}};
        probe.calibrate({fr.image}, {1});
        probe.segment(fr.image, 1);
        const std::vector<double> cloudRows = probe.cloudBaseRows();
        ImageF& img = fr.image;
        for (int x = 0; x < img.width(); ++x)
            for (int y = 0; y + 0.5 < cloudRows[size_t(x)] + 2; ++y)
                for (int c = 0; c < 3; ++c) {
                    const float grain = 0.01f * float(((x * 7919 + y * 104729 + c * 31) % 17) - 8) / 8.f;
                    img.at(x, y, c) = std::clamp(0.30f + grain, 0.f, 1.f);
                }
        SegmentFrameInfo info;
        const Mask m = seg.segment(img, fr.info.frame, &info);
        EXPECT_EQ(info.inCloudRows, 0) << "frame " << fr.info.frame;
        EXPECT_TRUE(m == before.segment(img, fr.info.frame)) << "frame " << fr.info.frame;
    }
    // The default clip's deck is darker than its funnel: nothing followed on any frame, and the
    // silhouettes are those of stopping at the cloud base.
    SynthOptions plain;
    plain.frames = 6;
    std::vector<SynthFrame> plainFrames, again;
    Segmenter follow = calibratedOnSynth(plain, {}, plainFrames);
    Segmenter stop = calibratedOnSynth(plain, stopAtBase, again);
    for (const SynthFrame& fr : plainFrames) {
        SegmentFrameInfo info;
        EXPECT_TRUE(follow.segment(fr.image, fr.info.frame, &info) == stop.segment(fr.image, fr.info.frame))
            << "frame " << fr.info.frame;
        EXPECT_EQ(info.inCloudRows, 0);
    }
}

// The same through H.264 and the footage reader, with the report, and for 1 and 2 threads.
TEST(Segmenter, CloudBandClipThroughFootageFollowsTheFunnel) {
    const fs::path dir = tempDir("cloudband");
    const SynthOutputs outs = writeSynthClip((dir / "synth").string(), inCloudClip(8));
    const auto truth = nlohmann::json::parse(readTextFile(outs.truthJson));
    auto run = [&](int threads) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
        FootageOptions fo;
        fo.workingWidth = 0;
        Footage footage(outs.clip, fo);
        SegmentOptions opts;
        opts.histogramFrames = 4;
        return segmentFootage(footage, opts);
    };
    const SegmentResult r = run(1), r2 = run(2);
    ASSERT_EQ(r.frames.size(), 8u);
    for (size_t i = 0; i < r.frames.size(); ++i) {
        EXPECT_TRUE(r.masks[i] == r2.masks[i]) << "frame " << r.frames[i];
        const Mask t = readMask(framePath(outs.truthDir, "silhouette", r.frames[i], "png"));
        const double iou = maskIoU(r.masks[i], t);
        EXPECT_GE(iou, 0.95) << "frame " << r.frames[i];
        EXPECT_GE(r.report.frames[i].inCloudRows, 10) << "frame " << r.frames[i];
        // truth.json: the row where the funnel fades inside the band.
        const double fade = truth["frames"][i]["in_cloud_top_row"].get<double>();
        EXPECT_NEAR(topRowOf(r.masks[i]) + 0.5, fade, 1.5) << "frame " << r.frames[i];
        std::printf("cloud-band mp4 frame %d IoU %.4f, %d rows in the cloud\n", r.frames[i], iou,
                    r.report.frames[i].inCloudRows);
    }
    writeSegmentOutputs((dir / "seg").string(), r);
    const auto report = nlohmann::json::parse(readTextFile((dir / "seg" / "segment_report.json").string()));
    EXPECT_EQ(report["frames"][0]["in_cloud_rows"].get<int>(), r.report.frames[0].inCloudRows);
    EXPECT_TRUE(report["options"]["follow_into_cloud"].get<bool>());
    fs::remove_all(dir);
}

// A frame right after a cut is segmented as if it were the clip's first: nothing of the shot
// before it (the previous frame's mask as a prior, the filtered threshold) reaches it, held
// frames included (the 8 calibration frames span the whole clip, so every frame waits for the
// calibration and is segmented from the hold). segmentFootage finds the cuts with the camera
// track, as the fit does.
TEST(Segmenter, AFrameRightAfterACutIsSegmentedAsIfCold) {
    const fs::path dir = tempDir("cuts");
    SynthOptions so = synthClip(240, 180, 12, 4);
    so.cutEvery = 4;  // cuts before frames 5 and 9, each shot its own scene
    so.video = false;
    const SynthOutputs outs = writeSynthClip((dir / "synth").string(), so);
    Footage footage(outs.clip);
    const SegmentOptions options;
    const SegmentResult r = segmentFootage(footage, options);
    ASSERT_EQ(r.masks.size(), 12u);
    // Without the cut test: the shot before reaches across.
    std::vector<Mask> warm;
    const SegmentReport warmReport = segmentFootage(
        footage, options, [&](SegmentedFrame&& f) { warm.push_back(std::move(f.mask)); }, false);
    for (const int cut : {5, 9}) {
        // The frame alone: a segmenter calibrated on the same frames, this frame its first.
        Segmenter cold(options);
        std::vector<ImageF> samples;
        for (int f : r.report.histogramFrames) samples.push_back(footage.read(f));
        cold.calibrate(samples, r.report.histogramFrames);
        SegmentFrameInfo info;
        const Mask alone = cold.segment(footage.read(cut), cut, &info);
        const size_t i = size_t(cut - 1);
        EXPECT_TRUE(r.masks[i] == alone) << "frame " << cut;
        EXPECT_EQ(r.report.frames[i].threshold, info.threshold) << "frame " << cut;
        EXPECT_EQ(r.report.frames[i].area, info.area) << "frame " << cut;
        size_t differ = 0;
        for (size_t k = 0; k < alone.data().size(); ++k) differ += alone.data()[k] != warm[i].data()[k];
        std::printf("frame %d after a cut: threshold %.5f cold, %.5f carried over from the shot before; %zu pixels "
                    "differ\n",
                    cut, info.threshold, warmReport.frames[i].threshold, differ);
        EXPECT_NE(warmReport.frames[i].threshold, info.threshold) << "the test needs a shot before that differs";
    }
    // Frames within a shot are segmented as without the cut test (with the prior).
    for (const size_t i : {1, 2, 3}) EXPECT_TRUE(r.masks[i] == warm[i]) << "frame " << i + 1;
    fs::remove_all(dir);
}
