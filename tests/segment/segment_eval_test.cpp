// The segmentation against the hand-checked evaluation set (tests/data/masks/<clip stem>/, issue
// 24): every real clip in ../shared/footage is segmented as `tornadovdb segment` does (all its
// frames, temporal prior on) and each checked frame's silhouette is compared with its mask. The
// floors are what the segmenter reaches now less a margin, so they catch a regression; the
// targets (IoU >= 0.90, foot within 3 px) are the and are printed beside the figures.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/image_io.h"
#include "tornado/core/mask_rows.h"
#include "tornado/footage/footage.h"
#include "tornado/segment/segmenter.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {

struct EvalClip {
    const char* stem;
    double minIoUFloor;     // the lowest checked frame's IoU may not fall below this
    double medianIoUFloor;  // nor the median over the checked frames
};

struct FrameFigures {
    int frame = 0;
    double iou = 0;
    int footError = 0, topError = 0;
};

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Segments `stem`'s clip and compares every frame listed in its masks.json; skips when the clip
// is not there.
std::vector<FrameFigures> evaluate(const std::string& stem) {
    const std::string clip = std::string(TORNADO_SHARED_DIR) + "/footage/" + stem + ".mp4";
    const std::string maskDir = std::string(TORNADO_TEST_DATA_DIR) + "/masks/" + stem;
    std::ifstream in(maskDir + "/masks.json");
    EXPECT_TRUE(in) << maskDir << "/masks.json missing";
    const nlohmann::json truth = nlohmann::json::parse(in);
    Footage footage(clip, FootageOptions{});
    EXPECT_EQ(footage.width(), truth.at("width").get<int>()) << stem;
    EXPECT_EQ(footage.height(), truth.at("height").get<int>()) << stem;
    const SegmentResult r = segmentFootage(footage, SegmentOptions{});
    std::vector<FrameFigures> out;
    for (const auto& [key, info] : truth.at("frames").items()) {
        const int frame = std::stoi(key);
        const auto at = std::find(r.frames.begin(), r.frames.end(), frame);
        EXPECT_NE(at, r.frames.end()) << stem << ": checked frame " << frame << " not segmented";
        if (at == r.frames.end()) continue;
        const Mask& ours = r.masks[size_t(at - r.frames.begin())];
        const Mask mask = readMask(framePath(maskDir, "mask", frame, "png"));
        const MaskRows o = maskRows(ours), t = maskRows(mask);
        // The mask file and its masks.json rows must agree, or the figures mean nothing.
        EXPECT_EQ(t.foot, info.at("foot_row").get<int>()) << stem << " frame " << frame;
        EXPECT_EQ(t.top, info.at("top_row").get<int>()) << stem << " frame " << frame;
        FrameFigures f;
        f.frame = frame;
        f.iou = maskIoU(ours, mask);
        // An empty silhouette has no foot: count it as missing the whole mask's height.
        f.footError = o.foot < 0 ? mask.height() : std::abs(o.foot - t.foot);
        f.topError = o.top < 0 ? mask.height() : std::abs(o.top - t.top);
        out.push_back(f);
    }
    std::sort(out.begin(), out.end(), [](const FrameFigures& a, const FrameFigures& b) { return a.frame < b.frame; });
    return out;
}

void checkClip(const EvalClip& c) {
    const std::string clip = std::string(TORNADO_SHARED_DIR) + "/footage/" + c.stem + ".mp4";
    if (!fs::exists(clip)) GTEST_SKIP() << "real footage not available: " << clip;
    const std::vector<FrameFigures> figs = evaluate(c.stem);
    ASSERT_GE(figs.size(), 6u) << c.stem << ": the evaluation set checks at least 6 frames a clip";
    std::vector<double> ious;
    for (const FrameFigures& f : figs) {
        std::printf("%s frame %4d IoU %.3f foot error %3d px top error %3d px\n", c.stem, f.frame, f.iou,
                    f.footError, f.topError);
        ious.push_back(f.iou);
    }
    const double mn = *std::min_element(ious.begin(), ious.end()), md = median(ious);
    std::printf("%s: min IoU %.3f median %.3f (floors %.2f / %.2f, target 0.90)\n", c.stem, mn, md, c.minIoUFloor,
                c.medianIoUFloor);
    EXPECT_GE(mn, c.minIoUFloor) << c.stem;
    EXPECT_GE(md, c.medianIoUFloor) << c.stem;
}

}  // namespace

TEST(SegmentEval, ConeStaticAgainstHandMasks) { checkClip({"cone_static_1080p", 0.84, 0.88}); }
TEST(SegmentEval, RainwrappedTreelineAgainstHandMasks) { checkClip({"rainwrapped_treeline_430x240", 0.71, 0.75}); }
// After the cut the silhouettes are not the funnel (docs/segment_eval.md): only the median holds a floor.
TEST(SegmentEval, DebrisHighviewAgainstHandMasks) { checkClip({"debris_highview_852x480", 0.0, 0.14}); }
