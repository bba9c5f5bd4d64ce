// The `segment` section's option table (core/option_table.h).
#include "tornado/segment/overlay.h"
#include "tornado/segment/segmenter.h"

namespace tornado {

const OptionTable<OverlayOptions>& overlayTable() {
    static const OptionTable<OverlayOptions> t = [] {
        using O = OverlayOptions;
        OptionTable<O> t("overlay");
        t.value("enabled", &O::enabled,
                "look for static overlays (logos, counters, watermarks, bars) and keep them out of every region");
        t.value("boxes", &O::boxes, "x0,y0,x1,y1[,...]: boxes always taken as overlay (working pixels, inclusive)",
                {0, 65536});
        t.value("sample_frames", &O::sampleFrames, "frames compared to find what stays fixed on the screen", {3, 1000});
        t.check([](const O& o, const std::string& path, std::vector<std::string>& out) {
            if (o.boxes.size() % 4)
                out.push_back(path + ".boxes has " + std::to_string(o.boxes.size()) +
                              " numbers; expected 4 a box (x0,y0,x1,y1)");
            for (size_t i = 0; i + 3 < o.boxes.size(); i += 4)
                if (o.boxes[i] > o.boxes[i + 2] || o.boxes[i + 1] > o.boxes[i + 3])
                    out.push_back(path + ".boxes box " + std::to_string(i / 4 + 1) + " (" + std::to_string(o.boxes[i]) +
                                  "," + std::to_string(o.boxes[i + 1]) + "," + std::to_string(o.boxes[i + 2]) + "," +
                                  std::to_string(o.boxes[i + 3]) + "): expected x0 <= x1 and y0 <= y1");
        });
        return t;
    }();
    return t;
}

const EnumNames& polarityNames() {
    static const EnumNames n("polarity", {"dark", "bright", "auto"});
    return n;
}

const EnumNames& thresholdRuleNames() {
    static const EnumNames n("threshold rule", {"otsu", "otsu3_lower", "otsu3_upper"});
    return n;
}

const OptionTable<SegmentOptions>& segmentTable() {
    static const OptionTable<SegmentOptions> t = [] {
        using S = SegmentOptions;
        OptionTable<S> t("segment");
        t.value("threshold", &S::threshold, "manual luminance threshold (null: the split of the sampled frames' histogram, Otsu's or the lower or "
                "upper of three classes, whose silhouettes the sky bounds best)", {0, 1},
                "--threshold");
        t.choice("polarity", &S::polarity, polarityNames(), "funnel darker or brighter than the sky (auto: dark unless its silhouettes are not bounded by sky and the bright side's are)", "--polarity");
        t.value("histogram_frames", &S::histogramFrames, "frames sampled for the global histogram", {1, 1000},
                "--histogram-frames");
        t.value("roi", &S::roi, "x0,y0,x1,y1: the funnel lies inside this box (working pixels)", {}, "--roi");
        t.value("ground_row", &S::groundRow, "first image row of the ground (working pixels; null: detect)", {0, 65536},
                "--ground-row");
        t.value("cloud_base_row", &S::cloudBaseRow, "first row below the cloud base (working pixels; null: detect)",
                {0, 65536}, "--cloud-base-row");
        t.value("seed", &S::seed, "x,y: a pixel inside the funnel (working pixels)", {}, "--seed");
        t.value("open_radius", &S::openRadius, "morphological opening radius (pixels)", {0, 50}, "--open-radius");
        t.value("close_radius", &S::closeRadius, "morphological closing radius (pixels)", {0, 50}, "--close-radius");
        t.value("temporal", &S::temporal, "use the previous frame's mask as a prior");
        t.value("follow_into_cloud", &S::followIntoCloud,
                "follow a funnel that stays darker than the cloud it enters up into the cloud, above the cloud base");
        t.value("calibration_hold_bytes", &S::calibrationHoldBytes,
                "decoded frames may wait this many bytes for the calibration's last frame (7 bytes a pixel); "
                "a longer selection is calibrated on frames spread over its first frames that fit");
        t.section("overlay", &S::overlay, overlayTable());
        return t;
    }();
    return t;
}

}  // namespace tornado
