#pragma once
/// \file density_source.h
/// What fills a volume. A DensitySource is one frame of one procedural density (the funnel's
/// shells and dust skirt, ...): density at a world point, the world box outside which it is 0, a
/// conservative maximum over a box (culling, empty-space skipping, majorants) and optionally a
/// colour. It also knows how to be baked cheaply: its SourceBaker lists the 8^3-voxel leaves it can
/// reach and fills them, each source culled its own way (Mitsuba keeps `Volume` (eval, max, bbox)
/// apart from the media that use it; pbrt-v4 names three places for a new medium).
///
/// The sources of a frame come from makeFrameSources(): the funnel's, then one per enabled volume
/// layer (volume_layer.h). The VDB cache bakes every source of the list into its volume's grids and
/// budgets the sum of their estimates; the preview and the render frame their cameras on the
/// funnel's bounds (frameBounds(), which the cache writes into each VDB).
/// No OpenVDB: leaves are plain arrays in OpenVDB's leaf order.

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "tornado/core/vec.h"

namespace tornado {

struct DensityParams;
class LayerSettings;
struct WindModel;
class FunnelShape;
enum class DensityEval : int;

/// The funnel's volume: its VDB sequence is the cache's prefix (tornado.####.vdb).
inline const char* const kFunnelVolume = "tornado";

/// An 8^3 leaf: the index of its first voxel (multiples of 8; voxel centres at index * voxel m).
struct LeafOrigin {
    int x = 0, y = 0, z = 0;
    bool operator==(const LeafOrigin& o) const { return x == o.x && y == o.y && z == o.z; }
};

/// Voxels per leaf and the offset of voxel (x, y, z) in a leaf's values (OpenVDB's leaf order).
inline constexpr int kLeafDim = 8, kLeafVoxels = 512;
inline constexpr int leafOffset(int x, int y, int z) { return (x * kLeafDim + y) * kLeafDim + z; }

/// The bake of one source on one grid (voxel size fixed).
class SourceBaker {
public:
    virtual ~SourceBaker() = default;
    /// The leaves where the source can be non-zero, in a fixed order (not the thread count's).
    virtual std::vector<LeafOrigin> candidateLeaves() const = 0;
    /// Adds the source's density at the 512 voxel centres of `leaf` into `values` (kLeafVoxels,
    /// leafOffset order); voxels it proves to be 0 are left as they are. Thread-safe; the values
    /// it adds are bit-identical to density() at those points.
    virtual void addLeaf(const LeafOrigin& leaf, float* values) const = 0;
};

class DensitySource;

/// The generic bake of a source: every leaf whose padded voxel box meets bounds() with a
/// non-zero maxDensity() is a candidate, and each of its voxels is density() at the centre. A
/// source with structure to exploit (the funnel's shell band) bakes its own way.
class BoundsBaker : public SourceBaker {
public:
    BoundsBaker(const DensitySource& source, double voxelMeters, double padMeters);
    std::vector<LeafOrigin> candidateLeaves() const override;
    void addLeaf(const LeafOrigin& leaf, float* values) const override;

private:
    const DensitySource& source_;
    double vs_, pad_;
};

/// One frame of a procedural density (unitless, >= 0; the renderer's extinction per unit density
/// is the medium's). Thread-safe (const after construction).
class DensitySource {
public:
    virtual ~DensitySource() = default;
    /// A short name for messages and metadata ("funnel").
    virtual std::string name() const = 0;
    /// The volume (VDB sequence) it is baked into: kFunnelVolume (the funnel's grids, with `vel`) or
    /// its layer's name (<volume>.####.vdb). Sources of one volume are summed.
    virtual std::string volume() const { return kFunnelVolume; }
    /// The voxel size (m) of its volume's grid, given the cache's (the funnel's) voxel size.
    virtual double voxelMeters(double cacheVoxelMeters) const { return cacheVoxelMeters; }
    /// The density below which its baked voxels stay inactive, given the cache's (density.cutoff,
    /// for the funnel's units): a thin layer scales it to its own.
    virtual double densityCutoff(double cacheCutoff) const { return cacheCutoff; }
    /// World box (metres, Y up) outside which the density is 0; empty when there is none.
    virtual BBox3 bounds() const = 0;
    /// Density at world point p (metres).
    virtual float density(const Vec3& p) const = 0;
    /// An upper bound of density() over `box` (world); 0 when the source is 0 everywhere in it.
    virtual float maxDensity(const BBox3& box) const = 0;
    /// The scattering colour (linear RGB) at p, when the source has one.
    virtual bool colour(const Vec3& p, Vec3& rgb) const {
        (void)p;
        (void)rgb;
        return false;
    }
    /// Bytes its baked grid needs at `voxelMeters` with `padMeters` kept around its support (an
    /// upper estimate, nothing allocated): the cache refuses frames over the budget with it.
    virtual double estimateGridBytes(double voxelMeters, double padMeters) const = 0;
    /// The bake on a grid of `voxelMeters` (index i at i * voxelMeters), keeping `padMeters` of
    /// candidate leaves around the support. The baker may refer to this source: it must not
    /// outlive it.
    virtual std::unique_ptr<SourceBaker> baker(double voxelMeters, double padMeters) const = 0;
};

/// What the sources of one frame are built from (pointers stay owned by the caller and must
/// outlive the sources).
struct SourceContext {
    const DensityParams* density = nullptr;  ///< the funnel's shells and skirt
    const LayerSettings* layers = nullptr;   ///< the volume layers' settings (null: no layer)
    const WindModel* wind = nullptr;  ///< swirls the textures
    const FunnelShape* shape = nullptr;  ///< the frame's funnel (metres)
    double timeSeconds = 0;  ///< the frame's time: swirl and rise phase
    double voxelMeters = 1;  ///< the grid the sources will be sampled on
    bool tabulate = true;  ///< false: estimates and bounds only (no noise tables)
    DensityEval eval = DensityEval(0);  ///< how the funnel evaluates (0: Culled, the default)
    /// The top fraction of the funnel's height the footage shows inside the cloud band (the
    /// silhouette followed it up there): funnel, so no layer's cloud hangs over it.
    double inCloudFraction = 0;
};

/// Every source of a frame, in bake order: the funnel's, then each enabled layer's
/// (volumeLayers()). A source that the settings disable is left out.
std::vector<std::unique_ptr<DensitySource>> makeFrameSources(const SourceContext& ctx);

class VolumeLayer;
/// One layer's source of a frame, for what draws it without baking (the sprite preview): null when
/// the layer is disabled or has none this frame.
std::unique_ptr<DensitySource> makeLayerSource(const VolumeLayer& layer, const SourceContext& ctx);

/// Where the funnel meets its cloud, for the wall cloud around it: the widest radius over the
/// top fifth of the funnel's height, centred on the radius²-weighted mean of its centres there,
/// at the funnel's top height.
struct FunnelTop {
    Vec3 centre;
    double radius = 0;
};
FunnelTop funnelTopOf(const FunnelShape& shape);

/// The union of the funnel's volume's sources' bounds: what an auto-framed camera frames (the
/// layers, the deck kilometres wide, are scenery).
BBox3 frameBounds(const std::vector<std::unique_ptr<DensitySource>>& sources);

}  // namespace tornado
