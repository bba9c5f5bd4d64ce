#pragma once
/// \file volume_grid.h
/// The renderer's view of one VDB frame: a density field it can sample (trilinear, world
/// metres), a coarse brick grid of conservative maxima for empty-space skipping and majorants,
/// and the optional wind (`vel`) field. OpenVDB and NanoVDB stay inside src/render/volume_grid.cpp.

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tornado/core/large_buffer.h"
#include "tornado/render/render_math.h"
#include "tornado/render/render_options.h"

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

/// The field's occupied 8^3 blocks copied into dense 9^3 arrays: the block's own voxels plus a
/// one-voxel apron toward +x, +y and +z, so every trilinear sample whose lower corner lies in the
/// block reads eight values of one contiguous array, with no tree walk (the renderer's
/// equivalent of a GPU brick pool). Index space: voxel centres at integer coordinates.
struct VoxelBlocks {
    static constexpr int kSize = 8, kPitch = 9, kVoxels = kPitch * kPitch * kPitch;
    int origin[3] = {0, 0, 0};   ///< index of block (0,0,0)'s first voxel (a multiple of 8)
    int dims[3] = {0, 0, 0};     ///< blocks along x, y, z
    std::vector<int32_t> slot;   ///< per block (x fastest): its slot, or -1 when all 9^3 are zero
    LargeVector<float> values;   ///< slot * kVoxels + (z * 9 + y) * 9 + x
    /// Coarse occupancy for skipping empty space: 1 where any of the 4^3 blocks of a 32^3-voxel
    /// cell is stored.
    static constexpr int kCoarse = 4;
    int coarseDims[3] = {0, 0, 0};
    std::vector<uint8_t> coarse;
    size_t slots() const { return values.size() / kVoxels; }
    /// Fills `coarse` from `slot`.
    void buildCoarse() {
        for (int a = 0; a < 3; ++a) coarseDims[a] = (dims[a] + kCoarse - 1) / kCoarse;
        coarse.assign(size_t(coarseDims[0]) * coarseDims[1] * coarseDims[2], 0);
        for (int z = 0; z < dims[2]; ++z)
            for (int y = 0; y < dims[1]; ++y)
                for (int x = 0; x < dims[0]; ++x)
                    if (slot[(size_t(z) * dims[1] + y) * dims[0] + x] >= 0)
                        coarse[(size_t(z / kCoarse) * coarseDims[1] + y / kCoarse) * coarseDims[0] + x / kCoarse] = 1;
    }
    /// Edge length, in voxels, of the empty region around index point q to skip: a whole coarse
    /// cell when it is empty, else one block.
    int emptyCell(const float q[3], int cell[3]) const {
        int b[3];
        for (int a = 0; a < 3; ++a) b[a] = floorInt((q[a] - float(origin[a])) * 0.125f);
        int c[3];
        bool inside = true;
        for (int a = 0; a < 3; ++a) {
            c[a] = b[a] >= 0 ? b[a] / kCoarse : -((-b[a] + kCoarse - 1) / kCoarse);
            inside = inside && c[a] >= 0 && c[a] < coarseDims[a];
        }
        if (inside && !coarse[(size_t(c[2]) * coarseDims[1] + c[1]) * coarseDims[0] + c[0]]) {
            for (int a = 0; a < 3; ++a) cell[a] = origin[a] + 8 * kCoarse * c[a];
            return 8 * kCoarse;
        }
        for (int a = 0; a < 3; ++a) cell[a] = origin[a] + 8 * b[a];
        return 8;
    }

    /// Where a trilinear sample at continuous index q reads: the slot's array offset of the lower
    /// corner and the fractional position. False when the sample is in no stored block (= 0).
    struct Cell {
        size_t base;
        float fx, fy, fz;
    };
    bool locate(float qx, float qy, float qz, Cell& c) const {
        // Far-away points would overflow int: they are outside every block anyway.
        if (!(std::fabs(qx) < 1e9f && std::fabs(qy) < 1e9f && std::fabs(qz) < 1e9f)) return false;
        const int x0 = floorInt(qx), y0 = floorInt(qy), z0 = floorInt(qz);
        const int ix = x0 - origin[0], iy = y0 - origin[1], iz = z0 - origin[2];
        if ((ix | iy | iz) < 0) return false;
        const int bx = ix >> 3, by = iy >> 3, bz = iz >> 3;
        if (bx >= dims[0] || by >= dims[1] || bz >= dims[2]) return false;
        const int32_t s = slot[(size_t(bz) * dims[1] + by) * dims[0] + bx];
        if (s < 0) return false;
        c.base = size_t(s) * kVoxels + size_t(((iz & 7) * kPitch + (iy & 7)) * kPitch + (ix & 7));
        c.fx = qx - float(x0);
        c.fy = qy - float(y0);
        c.fz = qz - float(z0);
        return true;
    }
    /// floor() as an int without a libm call (baseline x86-64 has no SSE4.1 round).
    static int floorInt(float x) {
        const int i = int(x);
        return i - (x < float(i));
    }
    /// Trilinear interpolation of `data` (kVoxels values per slot, this layout) at a located cell.
    template <typename T>
    static T trilinear(const T* data, const Cell& c) {
        const T* p = data + c.base;
        constexpr int X = 1, Y = kPitch, Z = kPitch * kPitch;
        const T a = p[0] + (p[X] - p[0]) * c.fx, b = p[Y] + (p[Y + X] - p[Y]) * c.fx;
        const T d = p[Z] + (p[Z + X] - p[Z]) * c.fx, e = p[Z + Y] + (p[Z + Y + X] - p[Z + Y]) * c.fx;
        const T ab = a + (b - a) * c.fy, de = d + (e - d) * c.fy;
        return ab + (de - ab) * c.fz;
    }
};

/// World (metres) -> continuous index coordinates (voxel centres at integers) of a grid of cubic
/// voxels: q = indexFromWorld * (p - origin), where indexFromWorld is an orthogonal matrix (any
/// rotation or axis permutation, mirrors included) divided by the voxel size. The renderer takes
/// rays into index space here: a ray p(t) = o + t d becomes q(t) = point(o) + t direction(d), t
/// still in metres. Axis-aligned grids (no rotation, the usual case) take the scale-only
/// arithmetic: exact, and no matrix product per sample.
struct IndexTransform {
    Vec3f origin;           ///< world position of index (0, 0, 0)
    float invVoxel = 1;     ///< 1 / voxel size (1/m)
    bool rotated = false;   ///< false: q = (p - origin) * invVoxel
    float rows[3][3] = {};  ///< when rotated: q[a] = dot(rows[a], p - origin), invVoxel included
    float voxel = 1;        ///< voxel size (m), for the inverse

    Vec3f point(const Vec3f& p) const {
        const Vec3f v = p - origin;
        return rotated ? apply(v) : v * invVoxel;
    }
    Vec3f direction(const Vec3f& d) const { return rotated ? apply(d) : d * invVoxel; }
    /// Index -> world: origin + indexFromWorld^-1 q.
    Vec3f worldPoint(const Vec3f& q) const {
        if (!rotated) return origin + q * voxel;
        // The rows are orthogonal with length 1/voxel: the inverse is the transpose times voxel^2.
        const float s = voxel * voxel;
        return origin + Vec3f{rows[0][0] * q.x + rows[1][0] * q.y + rows[2][0] * q.z,
                              rows[0][1] * q.x + rows[1][1] * q.y + rows[2][1] * q.z,
                              rows[0][2] * q.x + rows[1][2] * q.y + rows[2][2] * q.z} * s;
    }

private:
    Vec3f apply(const Vec3f& v) const {
        return {rows[0][0] * v.x + rows[0][1] * v.y + rows[0][2] * v.z, rows[1][0] * v.x + rows[1][1] * v.y + rows[1][2] * v.z,
                rows[2][0] * v.x + rows[2][1] * v.y + rows[2][2] * v.z};
    }
};

struct VolumeGridData;

/// Trilinearly interpolated fog-volume density (unitless, usually in [0, 1]) on a uniform voxel
/// grid. Cheap to copy (shared, immutable); safe to use from many threads through Samplers.
class VolumeGrid {
public:
    VolumeGrid() = default;  ///< an empty field: density 0 everywhere, no spans
    explicit VolumeGrid(std::shared_ptr<const VolumeGridData> data) : data_(std::move(data)) {}

    bool empty() const;
    /// World bounds (metres) of the occupied bricks; empty() when there is nothing to render.
    BBox3 bounds() const;
    /// World bounds of the occupied bricks that reach within `layerMeters` of the bottom of
    /// bounds(): the volume's foot (where a funnel touches the ground).
    BBox3 footprint(float layerMeters) const;
    /// Voxel edge length in metres (1 for an empty field).
    double voxelSize() const;
    /// Maximum density in the grid.
    float maxDensity() const;
    /// The dense blocks, or null when the field samples through NanoVDB.
    const VoxelBlocks* blocks() const;
    /// World point (m) -> continuous index coordinate (voxel centres at integers), and back.
    Vec3f indexOf(const Vec3f& p) const;
    Vec3f worldOf(const Vec3f& index) const;
    /// A world direction in index space (length |d| / voxel size): rays march the blocks with it.
    Vec3f indexDirectionOf(const Vec3f& d) const;
    /// The world <-> index map (identity for an empty field).
    const IndexTransform& indexTransform() const;
    const BrickGrid& bricks() const;

    /// Replaces `out` with the occupied-brick spans the ray crosses within [tMin, tMax] (metres),
    /// in increasing t order.
    void spans(const Ray& ray, float tMin, float tMax, std::vector<Span>& out) const;

    /// A per-thread lookup cursor (caches the tree path between nearby lookups).
    class Sampler {
    public:
        explicit Sampler(const VolumeGrid& field);
        ~Sampler();
        Sampler(Sampler&&) noexcept;
        Sampler(const Sampler&) = delete;
        Sampler& operator=(const Sampler&) = delete;
        /// Density at world point p (metres); 0 outside the grid.
        float operator()(const Vec3f& p) {
            if (!blocks_) return nanoSample(p);
            const Vec3f q = xf_.point(p);
            VoxelBlocks::Cell c;
            return blocks_->locate(q.x, q.y, q.z, c) ? VoxelBlocks::trilinear(blocks_->values.data(), c) : 0.f;
        }

    private:
        float nanoSample(const Vec3f& p);
        struct Impl;
        std::unique_ptr<Impl> impl_;  // NanoVDB accessor (null for blocks or an empty field)
        const VoxelBlocks* blocks_ = nullptr;
        IndexTransform xf_;
    };

private:
    std::shared_ptr<const VolumeGridData> data_;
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

struct ColourVolumeData;

/// A volume's colour (`Cd`, linear RGB, as our caches bake it from the footage and Houdini names
/// it), trilinearly interpolated at world points; zero outside its active region. The renderer
/// uses it, relative to its mean, as the tint of the light the medium scatters, or, for a grid
/// whose colour_role is radiance, as the radiance the medium emits where it is opaque.
class ColourVolume {
public:
    explicit ColourVolume(std::shared_ptr<const ColourVolumeData> data) : data_(std::move(data)) {}
    /// n colours along a row of world points p0, p0 + dp, ... (one accessor for the row).
    void sampleRow(const Vec3f& p0, const Vec3f& dp, int n, Vec3f* out) const;
    /// The mean colour over the grid's active voxels.
    Vec3f mean() const;
    /// The grid's colour_role is radiance (plate_gain.h): the colour is the radiance to show
    /// where the volume is opaque, not a tint of the light it scatters.
    bool isRadiance() const;

private:
    std::shared_ptr<const ColourVolumeData> data_;
};

/// One loaded VDB frame.
struct VdbFrame {
    std::string file;          ///< path it was read from
    std::string densityGrid;   ///< name of the grid rendered
    VolumeGrid density;
    std::optional<VelocityField> velocity;  ///< when the file holds a Vec3 grid of that name
    std::optional<ColourVolume> colour;     ///< when the file holds the colour grid asked for (`Cd`)
    /// The box the cache recorded as its density sources' bounds (file metadata frame_bounds_min/
    /// max; the preview frames the same box), else the occupied bricks: what an auto-framed camera
    /// frames.
    BBox3 framing;
    /// The density grid's `density_scale_hint` (our caches: the scale that makes the funnel's
    /// wall 3 optical depths thick at unit extinction); 0 when the file has none.
    double densityScaleHint = 0;
    /// Our cache's files: the volume's name (file metadata `volume`: "tornado", or the layer's of
    /// <layer>.####.vdb) and a layer's plate gain (`plate_gain`); "" when the file has none.
    std::string layer, plateGain;
    double readSeconds = 0;     ///< opening the file and reading the grids
    double prepareSeconds = 0;  ///< building the sampler's bricks, blocks or NanoVDB grid
};

/// Reads `path`, an OpenVDB file or a NanoVDB file (.nvdb, as `cache --nvdb` writes; recognised
/// by its magic number): the float grid `gridName` (or, when empty, `density` if present, else
/// the first float grid) and, when `velocityName` is not empty and present, that Vec3 grid.
/// Builds the brick grid and the sampler's blocks (or NanoVDB grid). Any rotation of the voxel
/// transform renders (IndexTransform); `up` turns Z-up files upright. Throws InputError naming the
/// file and grid for a missing or unreadable file, a missing grid (listing the grids present), a
/// grid that is not float (a `density` of another type is refused, naming it), a level set
/// (class `level set`: a signed distance field, not a density), no float grid at all, or a transform that is not linear, uniform and
/// orthogonal (frustum, non-cubic voxels, shear). `sampler` picks the density representation
/// (Auto = blocks unless their table would exceed 256 MB, then NanoVDB).
/// `colourName` (e.g. `Cd`; "" = none): that Vec3 grid, when present, as the frame's colour.
VdbFrame loadVdbFrame(const std::string& path, const std::string& gridName,
                      const std::string& velocityName, VolumeSampler sampler = VolumeSampler::Auto,
                      VolumeUp up = VolumeUp::Auto, const std::string& colourName = "");

/// The `density_scale_hint` of grid `gridName` ("" = `density`) of `path`, 0 when it has none
/// (reads only the metadata). For a .nvdb (no file metadata), that of the .vdb beside it, if any.
double densityScaleHintOf(const std::string& path, const std::string& gridName);

/// A .vdb's grids (their names, in file order) and its up axis (file metadata `up_axis`, as our
/// cache writes it; Y without one), from its metadata alone. InputError naming the file when it
/// is not a readable VDB.
struct VdbFileInfo {
    std::vector<std::string> grids;
    bool zUp = false;
    /// The grids whose colour_role (plate_gain.h) is radiance: colours to show, not to light.
    std::vector<std::string> radianceGrids;
};
VdbFileInfo vdbFileInfo(const std::string& path);

/// Why the .vdb or .nvdb at `path` is not a whole file ("" when it is): not a VDB, its header or
/// grid table cut short, or a grid ending past the end of the file. Reads the header and the
/// grid table only (a `run` checks every frame of a stage this way before it skips it).
std::string vdbFileProblem(const std::string& path);

/// Reads only the Vec3 grid `velocityName` of `path` (for the wind of frames a render skips);
/// empty when the file has no such grid. Throws InputError for an unreadable file.
std::optional<VelocityField> loadVelocityField(const std::string& path, const std::string& velocityName,
                                               VolumeUp up = VolumeUp::Auto);

}  // namespace tornado::render
