#pragma once
/// \file morphology.h
/// Binary morphology and connected components on masks (non-zero = inside, results use 255),
/// used to clean up thresholded silhouettes. All operations are deterministic: parallel loops
/// only write disjoint rows of a fresh output.

#include <cstdint>
#include <vector>

#include "tornado/core/image.h"

namespace tornado {

/// Dilation by a disk of `radius` pixels (radius <= 0 returns the mask unchanged, as 0/255).
Mask dilate(const Mask& mask, int radius);
/// Erosion by a disk of `radius` pixels; pixels outside the image count as outside.
Mask erode(const Mask& mask, int radius);
/// Opening (erode then dilate): removes specks and strands thinner than the disk.
Mask open(const Mask& mask, int radius);
/// Closing (dilate then erode): fills gaps and notches narrower than the disk. The image border
/// does not erode the result (the mask is padded by `radius` during the operation).
Mask close(const Mask& mask, int radius);
/// Fills holes: outside pixels not 4-connected to the image border become inside.
Mask fillHoles(const Mask& mask);

/// One 8-connected component of a mask.
struct Component {
    int label = 0;        ///< 1-based label in Components::labels
    size_t area = 0;      ///< pixels
    int x0 = 0, y0 = 0;   ///< inclusive bounding box, top-left
    int x1 = -1, y1 = -1; ///< inclusive bounding box, bottom-right
};

/// A horizontal run of one component's pixels: columns x0..x1 (inclusive) of row y.
struct ComponentRun {
    int y = 0, x0 = 0, x1 = -1;
    int label = 0;
};

/// Labelled 8-connected components; label 0 = outside. Labels follow raster order of each
/// component's first pixel, so they are deterministic.
struct Components {
    int width = 0, height = 0;
    std::vector<int> labels;             ///< width*height labels, row major
    std::vector<Component> components;   ///< components[i].label == i + 1
    std::vector<ComponentRun> runs;      ///< every run of inside pixels, in raster order
    int labelAt(int x, int y) const { return labels[size_t(y) * size_t(width) + size_t(x)]; }
};

/// Labels the 8-connected components of `mask`.
Components labelComponents(const Mask& mask);
/// The mask of the components whose labels are listed (255 inside).
Mask componentMask(const Components& cc, const std::vector<int>& labels);

}  // namespace tornado
