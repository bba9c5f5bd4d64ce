#pragma once
/// \file virtual_camera.h
/// The handheld virtual camera the camera-track tests and benchmark film synthetic clips with,
/// so their figures (docs/benchmarks.md, "Camera track accuracy") describe one camera.

#include "tornado/synth/synth_clip.h"

namespace tornado {

/// `o` filmed by a handheld camera: panning 1.5 px right and 0.4 px up, zooming in 0.4 % and
/// rolling 0.08 degrees a frame, shaking up to 1.5 px each way (scene motion, such as
/// cloudDrift, is left as it is).
inline SynthOptions handheldCamera(SynthOptions o) {
    o.cameraPanX = 1.5;
    o.cameraPanY = -0.4;
    o.cameraZoom = 0.004;
    o.cameraRollDegrees = 0.08;
    o.cameraJitter = 1.5;
    return o;
}

}  // namespace tornado
