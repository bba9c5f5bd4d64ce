#pragma once
/// \file mask_rows.h
/// The first and last image rows a mask covers: a silhouette's top (where it leaves the cloud)
/// and foot (where it meets the ground), as the segmentation benchmark compares them with
/// hand-checked masks.

#include "tornado/core/image.h"

namespace tornado {

struct MaskRows {
    int top = -1;   ///< first row holding a set pixel (-1: empty mask)
    int foot = -1;  ///< last row holding a set pixel (-1: empty mask)
};

inline MaskRows maskRows(const Mask& m) {
    MaskRows r;
    for (int y = 0; y < m.height(); ++y)
        for (int x = 0; x < m.width(); ++x)
            if (m.at(x, y)) {
                if (r.top < 0) r.top = y;
                r.foot = y;
                break;
            }
    return r;
}

}  // namespace tornado
