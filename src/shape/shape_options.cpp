// The `shape` section's option table (core/option_table.h).
#include "tornado/shape/funnel_shape.h"

namespace tornado {

const OptionTable<ShapeOptions>& shapeTable() {
    static const OptionTable<ShapeOptions> t = [] {
        using S = ShapeOptions;
        OptionTable<S> t("shape");
        t.value("funnel_height_m", &S::funnelHeightMeters, "height of the first frame's funnel (m)", {1, 1e5},
                "--funnel-height");
        t.value("meters_per_pixel", &S::metersPerPixel, "scale (m per pixel); 0 = from funnel_height_m", {0, 1e4},
                "--meters-per-pixel");
        t.value("depth_variation", &S::depthVariation, "spine depth sway / side sway (the paper's Y-Z fix)", {0, 10},
                "--depth-variation");
        t.value("shot", &S::shot, "the shot of the fit the 3D stages use: longest or its number (fit.json shots)", {},
                "--shot")
            .textFromNumbers();
        t.value("perspective_outline", &S::perspectiveOutline,
                "matched view: move each level's edges in by what its cross-section, seen from below as an "
                "ellipse, adds to the outline (the flare's underside and top)");
        return t;
    }();
    return t;
}

}  // namespace tornado
