#pragma once
/// \file synth_overlay.h
/// Overlays burnt into a synthetic clip after its sensor noise, as a broadcaster's are after
/// the camera's: a logo (a bright outlined badge with lettering) and a frame counter (a dark box
/// whose digits change every frame). The truth silhouette leaves out what they hide, and
/// truth/overlay.png is the pixels they cover, what segmentation must keep out of every region.

#include "tornado/core/image.h"
#include "tornado/core/option_table.h"

namespace tornado {

/// The scene keys footage.synthetic.overlay.*.
struct SynthOverlayOptions {
    bool logo = false;      ///< burn in a logo
    bool counter = false;   ///< burn in a frame counter
    double logoX = 0.86;    ///< the logo's centre, as fractions of the width ...
    double logoY = 0.9;     ///< ... and of the height
    bool any() const { return logo || counter; }
};

/// The pixels the overlays of `o` cover in a w x h frame (255), the same in every frame.
Mask synthOverlayMask(const SynthOverlayOptions& o, int w, int h);
/// Draws the overlays of `o` over frame `frame` (1-based) of an RGB image in [0,1].
void drawSynthOverlay(ImageF& image, const SynthOverlayOptions& o, int frame);

/// The footage.synthetic.overlay section's keys.
const OptionTable<SynthOverlayOptions>& synthOverlayTable();

}  // namespace tornado
