// The `footage.synthetic` section's option table (core/option_table.h).
#include "tornado/synth/synth_overlay.h"
#include "tornado/synth/synth_clip.h"

namespace tornado {

const OptionTable<SynthOverlayOptions>& synthOverlayTable() {
    static const OptionTable<SynthOverlayOptions> t = [] {
        using O = SynthOverlayOptions;
        OptionTable<O> t("overlay");
        t.value("logo", &O::logo, "burn in a logo (a white-bordered badge with lettering; truth/overlay.png)",
                {}, "--overlay-logo");
        t.value("counter", &O::counter, "burn in a frame counter (a dark box top left, its digits the frame number)",
                {}, "--overlay-counter");
        t.value("logo_x", &O::logoX, "the logo's centre, as a fraction of the width", {0, 1}, "--overlay-logo-x");
        t.value("logo_y", &O::logoY, "the logo's centre, as a fraction of the height", {0, 1}, "--overlay-logo-y");
        return t;
    }();
    return t;
}

const EnumNames& synthPresetNames() {
    static const EnumNames n("synthetic preset",
                             {"default", "lowering", "wedge", "rope", "frontlit", "rainwrapped", "treeline"});
    return n;
}

const OptionTable<SynthOptions>& synthTable() {
    static const OptionTable<SynthOptions> t = [] {
        using S = SynthOptions;
        OptionTable<S> t("footage.synthetic");
        t.choice("preset", &S::preset, synthPresetNames(),
                 "the scene drawn: a grey funnel under a flat base; a backlit cone widening into a lowering; a "
                 "wedge wider than tall; a white rope against blue sky; a sunlit cone against a dark storm; a funnel "
                 "through a rain curtain; a foot behind a tree line with power poles",
                 "--preset");
        t.value("width", &S::width, "frame width (pixels)", {32, 8192}, "--size");
        t.value("height", &S::height, "frame height (pixels)", {32, 8192}, "--height");
        t.value("frames", &S::frames, "frame count", {1, 100000}, "--frames");
        t.value("fps", &S::fps, "frames per second", {1e-3, 1000}, "--fps");
        t.value("seed", &S::seed, "random seed", {}, "--seed");
        t.value("noise", &S::noiseSigma, "per-pixel Gaussian sensor noise ([0,1] units)", {0, 0.5}, "--noise");
        t.value("crf", &S::crf, "H.264 quality, lower is better", {0, 51}, "--crf");
        t.value("sway", &S::swayPixels, "spine sway amplitude (pixels; 0 = 6% of the width)", {0, 1e5}, "--sway");
        t.value("breathe", &S::breathe, "relative radius oscillation amplitude", {0, 0.5}, "--breathe");
        t.value("funnel_in_cloud", &S::funnelInCloud,
                "how far the funnel stays visible inside a lighter cloud band above the cloud base (fraction of "
                "the height; 0 = no band)",
                {0, 0.15}, "--funnel-in-cloud");
        t.value("two_colour_funnel", &S::twoColourFunnel,
                "draw the funnel warm left of its spine and cool right of it (truth.json: funnel_left, funnel_right)",
                {}, "--two-colour-funnel");
        t.value("funnel_shade", &S::funnelShade,
                "how much lighter (sRGB) the funnel is at its foot than at its top, about its pixels' mean height",
                {0, 0.3}, "--funnel-shade");
        t.value("video", &S::video, "write clip.mp4 (else a PNG sequence)");
        t.value("camera_pan_x", &S::cameraPanX, "virtual camera: pixels per frame the view moves right", {-1e4, 1e4},
                "--camera-pan-x");
        t.value("camera_pan_y", &S::cameraPanY, "virtual camera: pixels per frame the view moves down", {-1e4, 1e4},
                "--camera-pan-y");
        t.value("camera_zoom", &S::cameraZoom, "virtual camera: relative zoom per frame (0.004 = 0.4 % closer)",
                {-0.2, 0.2}, "--camera-zoom");
        t.value("camera_roll_degrees", &S::cameraRollDegrees, "virtual camera: degrees per frame the view turns",
                {-10, 10}, "--camera-roll");
        t.value("camera_jitter", &S::cameraJitter, "virtual camera: handheld shake, pixels each way", {0, 1e3},
                "--camera-jitter");
        t.value("cut_every", &S::cutEvery, "a hard cut every this many frames (0 = one shot)", {0, 100000},
                "--cut-every");
        t.value("cloud_drift", &S::cloudDrift, "pixels per frame the cloud base's texture drifts", {-100, 100},
                "--cloud-drift");
        t.value("motion_blur", &S::motionBlur, "camera positions averaged over a frame (1 = no motion blur)", {1, 64},
                "--motion-blur");
        t.section("overlay", &S::overlay, synthOverlayTable());
        return t;
    }();
    return t;
}

}  // namespace tornado
