// The `extend` section's option table (core/option_table.h).
#include "tornado/motion/video_texture.h"

namespace tornado {

const OptionTable<ExtendOptions>& extendTable() {
    static const OptionTable<ExtendOptions> t = [] {
        using E = ExtendOptions;
        OptionTable<E> t("extend");
        t.value("seed", &E::seed, "random seed of the transitions", {}, "--seed");
        t.value("alpha", &E::alpha,
                "future-cost discount (0 = no future cost: play then gets stuck in short loops by the clip's end)",
                {0, 0.99999}, "--alpha");
        t.value("sigma_factor", &E::sigmaFactor,
                "transition temperature sigma as a multiple of the mean frame distance (larger = more varied jumps)",
                {1e-4, 100}, "--sigma-factor");
        t.value("mean_run_frames", &E::meanRunFrames, "target mean frames between jumps", {2, 1e6}, "--mean-run");
        t.value("blend_frames", &E::blendFrames, "frames over which a jump's offset eases out, at least", {1, 1000},
                "--blend");
        t.value("min_jump_frames", &E::minJumpFrames, "a jump skips at least this many source frames", {1, 100000},
                "--min-jump");
        return t;
    }();
    return t;
}

}  // namespace tornado
