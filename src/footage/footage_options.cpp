// The `footage` section's option table (core/option_table.h).
#include "tornado/footage/footage.h"

namespace tornado {

const OptionTable<FootageOptions>& footageTable() {
    static const OptionTable<FootageOptions> t = [] {
        using F = FootageOptions;
        OptionTable<F> t("footage");
        t.value("frames", &F::frames, "frames to use: 1-241, 1-90x2, 5,7,9, 10-, all (or a JSON list, [5,7,9])", {},
                "--frames")
            .textFromNumbers();
        t.value("width", &F::workingWidth, "working width in pixels (0 = native)", {0, 65536}, "--width");
        t.value("fps", &F::fps, "frame rate override (0 = the clip's; sequences default to 24)", {0, 1000}, "--fps");
        return t;
    }();
    return t;
}

}  // namespace tornado
