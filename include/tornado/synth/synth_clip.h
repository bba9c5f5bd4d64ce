#pragma once
/// \file synth_clip.h
/// Synthetic tornado footage with ground truth: a dark funnel whose spine sways and whose radius
/// breathes, under a dark cloud base and over dark ground, with sensor noise, written as a
/// compressed video (ffmpeg, H.264) or a PNG sequence, plus true silhouettes and parameters.

#include <cstdint>
#include <string>
#include <vector>

#include "tornado/core/option_table.h"
#include "tornado/core/affine2.h"
#include "tornado/core/image.h"
#include "tornado/fit/revolute_model.h"
#include "tornado/synth/synth_overlay.h"

namespace tornado {

/// What a synthetic clip shows (footage.synthetic.preset), each drawn with its truth:
/// - Default: a grey funnel under a flat storm base over dark ground;
/// - Lowering: backlit, a dark cone widening into a lowering that hangs from a base filling the
///   top of the frame, the ground a thin strip at the bottom;
/// - Wedge: a dark wedge wider than it is tall;
/// - Rope: a thin white rope under a bright cumulus base against blue sky (a bright funnel);
/// - FrontLit: a sunlit tan cone against a dark storm (a bright funnel);
/// - RainWrapped: the funnel seen through an uneven rain curtain, at low contrast;
/// - TreeLine: the funnel's foot behind a tree line, power poles standing in front of it.
enum class SynthPreset { Default, Lowering, Wedge, Rope, FrontLit, RainWrapped, TreeLine };
/// The one spelling of each preset: default, lowering, wedge, rope, frontlit, rainwrapped, treeline.
const EnumNames& synthPresetNames();

/// Settings of a synthetic clip.
struct SynthOptions {
    SynthPreset preset = SynthPreset::Default;
    int width = 480;
    int height = 360;
    int frames = 48;
    double fps = 24;
    uint64_t seed = 1;
    double noiseSigma = 0.02;      ///< per-pixel Gaussian sensor noise, in [0,1] units
    bool video = true;             ///< true: clip.mp4 through ffmpeg; false: PNG sequence only
    int crf = 23;                  ///< H.264 quality (lower = better)
    double swayPixels = 0;         ///< spine sway amplitude; 0 = 6% of the width
    double breathe = 0.12;         ///< relative radius oscillation amplitude
    /// How far the funnel stays visible above the cloud base, as a fraction of the height: a
    /// lighter cloud band hangs under the storm base and the (darker) funnel goes on up into it
    /// before it fades over 4 px (the truth includes it, down to where its opacity is 1/2).
    /// 0 (the default): no band, the funnel vanishes at the cloud base.
    double funnelInCloud = 0;
    /// The funnel drawn in two colours split at its spine, warm on the left, cool on the right (a
    /// lit side: what the footage's colour in Cd must keep on the matching sides). false: one grey.
    bool twoColourFunnel = false;
    /// How much lighter (display sRGB) the funnel is at its foot than at its top, as real funnels
    /// (dust-lit below, in the storm's shadow under its base); centred on the funnel's mean
    /// height over its pixels, so its mean colour is truth.json's funnel.
    double funnelShade = 0.08;
    // A virtual camera moving over the scene (all 0: a steady camera). Within a shot, frame i (0
    // at the shot's first frame) sees the scene through
    // scene = c + pan * i + jitter + R(roll * i) (p - c) / (1 + zoom)^i, c the image centre.
    double cameraPanX = 0;      ///< pixels per frame the view moves right (the scene moves left)
    double cameraPanY = 0;      ///< pixels per frame the view moves down
    double cameraZoom = 0;      ///< relative zoom per frame (0.004: 0.4 % closer each frame)
    double cameraRollDegrees = 0;  ///< degrees per frame the view turns
    double cameraJitter = 0;    ///< handheld shake: up to this many pixels each way, per frame
    int cutEvery = 0;           ///< a hard cut every this many frames (0: one shot); each shot its own seed
    double cloudDrift = 0;      ///< pixels per frame the cloud base's texture drifts right
    int motionBlur = 1;         ///< camera positions averaged over the frame interval (1: none)
    SynthOverlayOptions overlay;  ///< a logo and a frame counter burnt in (synth_overlay.h)
    bool movingCamera() const {
        return cameraPanX != 0 || cameraPanY != 0 || cameraZoom != 0 || cameraRollDegrees != 0 || cameraJitter != 0 ||
               motionBlur > 1;
    }
};

/// Frame `frame`'s pixels (continuous coordinates) -> the scene's, the virtual camera of
/// `options` at time `frameTime` within the frame (0 = the exposure's middle, in frames).
Affine2 synthSceneFromFrame(const SynthOptions& options, int frame, double frameTime = 0);
/// The 0-based shot of `frame` (cutEvery).
int synthShotOf(const SynthOptions& options, int frame);

/// The true funnel of one frame, sampled as model parameters at `truthSegments` segments.
struct SynthFrameTruth {
    int frame = 0;           ///< 1-based
    FunnelParams params;     ///< piecewise-linear sampling of the true smooth funnel, in scene pixels
                             ///< (the frame's without a camera)
    Affine2 sceneFromFrame;  ///< the virtual camera (identity without one)
    int shot = 0;            ///< 0-based shot (cutEvery)
    int cloudBaseRow = 0;    ///< mean row of the cloud base
    /// Row where the funnel fades inside the cloud band (continuous coordinates; -1 without a band).
    double inCloudTopRow = -1;
    int groundRow = 0;       ///< mean row of the horizon/ground line
};

/// A rendered frame and its exact silhouette (the funnel pixels visible between cloud and ground).
struct SynthFrame {
    ImageF image;  ///< RGB in [0,1], before compression
    Mask truth;
    SynthFrameTruth info;
};

/// Renders frame `frame` (1-based) of the synthetic clip; a pure function of options and frame.
/// `withFunnel` false: the same frame (sky, cloud, ground, noise) without the funnel, the truth
/// of its clean plate (the truth mask is the funnel's all the same).
SynthFrame renderSynthFrame(const SynthOptions& options, int frame, bool withFunnel = true);

/// Paths written by writeSynthClip.
struct SynthOutputs {
    std::string clip;           ///< DIR/clip.mp4, or the PNG sequence pattern DIR/frames/frame.####.png
    std::string truthDir;       ///< DIR/truth (silhouette.####.png)
    std::string truthJson;      ///< DIR/truth.json
};

/// Writes the clip, the true silhouettes and truth.json into `dir`, showing progress. truth.json
/// also records the colours the clip is drawn with ("colours": display sRGB as drawn and linear),
/// what the plate analysis (look/plate_analysis.h) is checked against.
/// Throws OutputError when `dir` is not writable or ffmpeg fails.
SynthOutputs writeSynthClip(const std::string& dir, const SynthOptions& options);

/// The `footage.synthetic` section's keys and ranges (the `synth` command's settings).
const OptionTable<SynthOptions>& synthTable();

}  // namespace tornado
