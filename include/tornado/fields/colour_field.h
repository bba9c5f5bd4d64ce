#pragma once
/// \file colour_field.h
/// A colour over space for one frame: what the cache bakes into a volume's `Cd` grid (Houdini's
/// name, Blender's Principled Volume "Color Attribute") and the renderer uses as the scattering
/// colour. The footage-projected colour of the funnel and the deck is one (look/plate_colour.h).

#include "tornado/core/vec.h"

namespace tornado {

/// Linear RGB colour at world points (metres, Y up). Thread-safe (const after construction).
class ColourField {
public:
    virtual ~ColourField() = default;
    /// The colour at p, each channel in [0, 1].
    virtual Vec3 colour(const Vec3& p) const = 0;
};

}  // namespace tornado
