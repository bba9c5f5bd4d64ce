#pragma once
/// \file brick_dda.h
/// (private) Amanatides-Woo traversal of a BrickGrid.

#include <vector>

#include "tornado/render/volume_grid.h"

namespace tornado::render {

/// Appends the spans of occupied bricks along a ray given in continuous index space: index
/// position = idxOrigin + t * idxDir (t in metres, voxel centres at integers), within [tMin, tMax].
void brickSpans(const BrickGrid& bricks, const Vec3f& idxOrigin, const Vec3f& idxDir, float tMin,
                float tMax, std::vector<Span>& out);

}  // namespace tornado::render
