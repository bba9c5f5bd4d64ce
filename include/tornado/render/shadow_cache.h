#pragma once
/// \file shadow_cache.h
/// A per-frame light-space optical-depth grid (a deep shadow map for a distant light): one
/// march per light-space texel bakes the density integral toward the light at every depth, so a
/// shadow lookup is one trilinear fetch instead of a shadow ray (Lokovic & Veach 2000).

#include <vector>

#include "tornado/render/volume_grid.h"

namespace tornado::render {

/// Optical depth toward a directional light, in density x metres (multiply by sigma_t per metre).
class TransmittanceCache {
public:
    TransmittanceCache() = default;
    /// Bakes for light direction `toLight` (unit, pointing at the light) with cells of
    /// `cellMeters`, enlarged as needed to stay within `maxCells` nodes. Multithreaded (TBB);
    /// the result does not depend on the thread count.
    TransmittanceCache(const VolumeGrid& field, const Vec3f& toLight, float cellMeters, size_t maxCells);

    /// Integral of density from p to the light (density x m); 0 outside the baked region's
    /// light footprint.
    float opticalDepth(const Vec3f& p) const;
    /// opticalDepth at p0, p0 + dp, ..., p0 + (n - 1) dp into out[0], out[stride], ...: the same
    /// values, computed incrementally (for baking a row of voxels).
    void opticalDepthRow(const Vec3f& p0, const Vec3f& dp, int n, float* out, size_t stride) const;
    bool empty() const { return tau_.empty(); }
    /// Cell size actually used (m) and the number of nodes.
    float cellMeters() const { return h_; }
    size_t nodes() const { return tau_.size(); }

private:
    Vec3f origin_, u_, v_, w_;  // w_ = direction the light travels
    float h_ = 1, invH_ = 1;
    int n_[3] = {0, 0, 0};      // cells per axis (nodes = n + 1)
    LargeVector<float> tau_;
};

}  // namespace tornado::render
