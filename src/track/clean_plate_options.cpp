// The `plate` section's keys (apart from clean_plate.cpp, which is the one to use OpenCV).
#include "tornado/track/clean_plate.h"

namespace tornado {

const EnumNames& plateInpaintNames() {
    static const EnumNames n("plate inpainting", {"rows", "telea"});
    return n;
}

const OptionTable<CleanPlateOptions>& cleanPlateTable() {
    static const OptionTable<CleanPlateOptions> t = [] {
        using P = CleanPlateOptions;
        OptionTable<P> t("plate");
        t.value("enabled", &P::enabled,
                "make plate/clean.####.exr (the footage without its funnel) for the frames the render and the deck "
                "use; off: they use the raw footage");
        t.value("margin", &P::marginFraction, "the silhouette grown by this fraction of the width before it is removed",
                {0, 0.5});
        t.value("dust_widths", &P::dustWidths,
                "the dust at the foot removed with it: an ellipse this many foot widths across (0 = none)", {0, 50});
        t.value("dust_min", &P::dustMinFraction, "the dust ellipse at least this fraction of the width across",
                {0, 1});
        t.value("samples", &P::samples, "frames of the shot the temporal median is taken over (spread evenly)",
                {1, 1000});
        t.value("min_frames", &P::minFrames,
                "a removed pixel takes the median of the frames that see it free when at least this many do; else "
                "it is inpainted",
                {1, 1000});
        t.choice("inpaint", &P::inpaint, plateInpaintNames(),
                 "how pixels no other frame sees free are filled: rows (across each row from the plate either side "
                 "of the hole: sky, cloud base and horizon lie in rows) or telea (fast marching from all around)");
        t.value("inpaint_radius", &P::inpaintRadius, "neighbourhood of Telea's inpainting (pixels)", {1, 100});
        return t;
    }();
    return t;
}

}  // namespace tornado
