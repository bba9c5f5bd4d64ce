#pragma once
// Synthetic fits for the cache tests: a static cone-like funnel in a 480x360 image, packaged
// into a FitSequence, so the tests never depend on the fitter.
#include <string>

#include "tornado/fit/fit_io.h"

namespace tornado::test {

/// A funnel whose radius grows from 12 px at the ground to 40 px at the top, 200 px tall.
inline FunnelParams syntheticParams(double sway = 0) {
    FunnelParams p;
    p.x = 240 + sway;
    p.y = 320;
    p.height = 200;
    p.left = {-12, -15, -21, -29, -40};
    p.right = {12, 15, 21, 29, 40};
    return p;
}

/// `frames` identical frames (1..frames) at `fps`.
inline FitSequence syntheticSequence(int frames, double fps = 24) {
    FitSequence seq;
    seq.imageWidth = 480;
    seq.imageHeight = 360;
    seq.fps = fps;
    seq.segments = 4;
    seq.sourceClip = "synthetic.mp4";
    for (int f = 1; f <= frames; ++f) {
        FitFrame ff;
        ff.frame = f;
        ff.params = syntheticParams();
        ff.iou = 1;
        seq.frames.push_back(ff);
    }
    return seq;
}

}  // namespace tornado::test
