#pragma once
/// \file density_field.h
/// The renderer's view of one VDB frame: a density field it can sample (trilinear, world
/// metres), a coarse brick grid of conservative maxima for empty-space skipping and majorants,
/// and the optional wind (`vel`) field. OpenVDB and NanoVDB stay inside src/render/vdb_volume.cpp.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tornado/render/render_math.h"

namespace tornado::render {

/// An interval [t0, t1] (metres along a ray) inside one occupied brick, with an upper bound of
/// the (unscaled) density anywhere in it.
struct Span {
    float t0, t1, majorant;
};

/// Occupied bricks (brickVoxels^3 voxels each) with the maximum density over each brick dilated
/// by one voxel, so the bound also holds for trilinear samples anywhere in the brick.
struct BrickGrid {
    int originIndex[3] = {0, 0, 0};  ///< index coordinate of brick (0,0,0)'s first voxel
    int dims[3] = {0, 0, 0};         ///< bricks along x, y, z
    int brickVoxels = 8;
    std::vector<float> maxDensity;   ///< x fastest; 0 = empty brick
    float at(int i, int j, int k) const { return maxDensity[(size_t(k) * dims[1] + j) * dims[0] + i]; }
};

struct DensityFieldData;

/// Trilinearly interpolated fog-volume density (unitless, usually in [0, 1]) on a uniform voxel
/// grid. Cheap to copy (shared, immutable); safe to use from many threads through Samplers.
class DensityField {
public:
    DensityField() = default;  ///< an empty field: density 0 everywhere, no spans
    explicit DensityField(std::shared_ptr<const DensityFieldData> data) : data_(std::move(data)) {}

    bool empty() const;
    /// World bounds (metres) of the occupied bricks; empty() when there is nothing to render.
    BBox3 bounds() const;
    /// Voxel edge length in metres (1 for an empty field).
    double voxelSize() const;
    /// Maximum density in the grid.
    float maxDensity() const;
    const BrickGrid& bricks() const;

    /// Replaces `out` with the occupied-brick spans the ray crosses within [tMin, tMax] (metres),
    /// in increasing t order.
    void spans(const Ray& ray, float tMin, float tMax, std::vector<Span>& out) const;

    /// A per-thread lookup cursor (caches the tree path between nearby lookups).
    class Sampler {
    public:
        explicit Sampler(const DensityField& field);
        ~Sampler();
        Sampler(Sampler&&) noexcept;
        Sampler(const Sampler&) = delete;
        Sampler& operator=(const Sampler&) = delete;
        /// Density at world point p (metres); 0 outside the grid.
        float operator()(const Vec3f& p);

    private:
        struct Impl;
        std::unique_ptr<Impl> impl_;
    };

private:
    std::shared_ptr<const DensityFieldData> data_;
};

struct VelocityFieldData;

/// Trilinearly interpolated wind velocity (m/s, world axes) from a `vel` Vec3 grid.
class VelocityField {
public:
    explicit VelocityField(std::shared_ptr<const VelocityFieldData> data) : data_(std::move(data)) {}
    /// Velocity at world point p (metres); zero outside the grid's active region.
    Vec3f operator()(const Vec3f& p) const;
    BBox3 bounds() const;

private:
    std::shared_ptr<const VelocityFieldData> data_;
};

/// One loaded VDB frame.
struct VdbFrame {
    std::string file;          ///< path it was read from
    std::string densityGrid;   ///< name of the grid rendered
    DensityField density;
    std::optional<VelocityField> velocity;  ///< when the file holds a Vec3 grid of that name
};

/// Reads `path`: the float grid `gridName` (or, when empty, `density` if present, else the first
/// float grid) and, when `velocityName` is not empty and present, that Vec3 grid. Converts to
/// NanoVDB and builds the brick grid. Throws InputError naming the file and grid for a missing or
/// unreadable file, a missing grid (listing the grids present), a grid that is not float, no
/// float grid at all, or a transform that is not a uniform scale plus translation.
VdbFrame loadVdbFrame(const std::string& path, const std::string& gridName,
                      const std::string& velocityName);

}  // namespace tornado::render
