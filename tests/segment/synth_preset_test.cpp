// The segmenter on each synthetic preset (footage.synthetic.preset, issue 24): the funnel under a
// lowering, a wedge, a rope, a front-lit cone, a rain-wrapped funnel and a foot behind a tree line,
// each against its truth silhouette on a few frames of a small clip.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "tornado/core/image_io.h"
#include "tornado/core/mask_rows.h"
#include "tornado/segment/segmenter.h"
#include "tornado/synth/synth_clip.h"

using namespace tornado;

namespace {

struct PresetResult {
    Polarity polarity = Polarity::Auto;  ///< the side the calibration chose
    double minIoU = 1;
    int worstFootError = 0;
    int noFunnel = 0;
};

// Segments frames 1, 9, 17, 25 of a 400x300 clip of `preset` (calibrated on the same frames, as
// `segment` calibrates on frames spread over the selection) with the default options.
PresetResult segmentPreset(SynthPreset preset, uint64_t seed) {
    SynthOptions so;
    so.preset = preset;
    so.width = 400;
    so.height = 300;
    so.seed = seed;
    std::vector<SynthFrame> frames;
    std::vector<ImageF> images;
    std::vector<int> numbers;
    for (int f = 1; f <= 25; f += 8) {
        frames.push_back(renderSynthFrame(so, f));
        images.push_back(frames.back().image);
        numbers.push_back(f);
    }
    SegmentOptions opts;
    Segmenter seg{opts};
    seg.calibrate(images, numbers);
    PresetResult r;
    r.polarity = seg.report().polarity;
    const char* dump = std::getenv("TORNADO_PRESET_DUMP");  // a folder: frames, truth and ours as PNGs
    for (const SynthFrame& fr : frames) {
        SegmentFrameInfo info;
        const Mask m = seg.segment(fr.image, fr.info.frame, &info);
        const double iou = maskIoU(m, fr.truth);
        const MaskRows ours = maskRows(m), truth = maskRows(fr.truth);
        const int footError = ours.foot < 0 ? 999 : std::abs(ours.foot - truth.foot);
        std::printf("%s frame %d IoU %.4f foot %d (truth %d) top %d (truth %d) confidence %.3f\n",
                    synthPresetNames()(preset).c_str(), fr.info.frame, iou, ours.foot, truth.foot, ours.top, truth.top,
                    info.confidence);
        if (dump) {
            const std::string stem = std::string(dump) + "/" + synthPresetNames()(preset) + "." + std::to_string(fr.info.frame);
            writeImage8(stem + ".frame.png", fr.image);
            writeMask(stem + ".truth.png", fr.truth);
            writeMask(stem + ".ours.png", m);
        }
        r.minIoU = std::min(r.minIoU, iou);
        r.worstFootError = std::max(r.worstFootError, footError);
        r.noFunnel += info.noFunnel;
    }
    return r;
}

// The target is IoU >= 0.95 on every preset; `floor` is lower where the method does not
// reach it yet (the figure reached, a little under it, so a step back fails).
void expectPreset(SynthPreset preset, Polarity side, double floor = 0.95) {
    const PresetResult r = segmentPreset(preset, 3);
    EXPECT_EQ(r.polarity, side) << "the side chosen by the calibration";
    EXPECT_EQ(r.noFunnel, 0);
    EXPECT_GE(r.minIoU, floor);
    EXPECT_LE(r.worstFootError, 3);
}

}  // namespace

// Below 0.95: the top rows take in the lowering's flank where it meets one side of the funnel
// lower than the other (0.88-0.94 on these frames).
TEST(SynthPreset, LoweringFillingTheTopOfTheFrame) { expectPreset(SynthPreset::Lowering, Polarity::Dark, 0.87); }
TEST(SynthPreset, WedgeWiderThanTall) { expectPreset(SynthPreset::Wedge, Polarity::Dark); }
// Below 0.95: a rope 6-16 px wide loses a few per cent to its top and foot rows (0.939-0.951).
TEST(SynthPreset, WhiteRopeAgainstBlueSky) { expectPreset(SynthPreset::Rope, Polarity::Bright, 0.93); }
TEST(SynthPreset, FrontLitConeOnADarkStorm) { expectPreset(SynthPreset::FrontLit, Polarity::Bright); }
TEST(SynthPreset, RainWrappedFunnel) { expectPreset(SynthPreset::RainWrapped, Polarity::Dark); }
TEST(SynthPreset, TreeLineWithPowerPoles) { expectPreset(SynthPreset::TreeLine, Polarity::Dark); }

// The presets are drawn as the default clip is: a pure function of options and frame. The
// treeline preset's truth is the funnel's visible pixels: its foot, behind the tree crowns, ends
// above the ground line.
TEST(SynthPreset, DrawnDeterministicallyTreeLineHidesTheFoot) {
    SynthOptions so;
    so.preset = SynthPreset::TreeLine;
    so.width = 400;
    so.height = 300;
    so.seed = 3;
    const SynthFrame a = renderSynthFrame(so, 5), b = renderSynthFrame(so, 5);
    EXPECT_EQ(a.image.data(), b.image.data());
    EXPECT_EQ(a.truth.data(), b.truth.data());
    EXPECT_LT(maskRows(a.truth).foot, a.info.groundRow - 1);
}
