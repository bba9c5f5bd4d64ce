// The only renderer file that includes OpenVDB and NanoVDB: reads VDB frames, converts the
// density grid to NanoVDB for fast trilinear lookups and builds the brick majorant grid.
#include <openvdb/openvdb.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tree/LeafManager.h>

#include <nanovdb/util/IO.h>
#include <nanovdb/util/NanoToOpenVDB.h>
#include <nanovdb/util/OpenToNanoVDB.h>
#include <nanovdb/util/SampleFromVoxels.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <vector>

#include "brick_dda.h"
#include "tornado/core/error.h"
#include "tornado/core/plate_gain.h"
#include "tornado/core/log.h"
#include "tornado/render/volume_grid.h"

namespace fs = std::filesystem;

namespace tornado::render {

struct VolumeGridData {
    nanovdb::GridHandle<nanovdb::HostBuffer> handle;
    const nanovdb::FloatGrid* grid = nullptr;  // when sampling through NanoVDB
    VoxelBlocks blocks;
    bool useBlocks = false;
    BrickGrid bricks;
    double voxel = 1;
    IndexTransform xf;  // world <-> index
    BBox3 bounds;
    float maxDensity = 0;
};

struct VelocityFieldData {
    openvdb::Vec3SGrid::ConstPtr grid;
    bool zUp = false;  // the file is Z-up: render (x, y, z) is file (x, -z, y)
};

struct ColourVolumeData {
    openvdb::Vec3SGrid::ConstPtr grid;
    bool zUp = false;
    Vec3f mean;
    bool radiance = false;  ///< its colour_role metadata says radiance
};

namespace {

// The renderer's Y-up world from a Z-up file's axes, and back: (x, y, z) -> (x, z, -y).
openvdb::Vec3d renderFromZUp(const openvdb::Vec3d& v) { return {v.x(), v.z(), -v.y()}; }
openvdb::Vec3d zUpFromRender(const openvdb::Vec3d& v) { return {v.x(), -v.z(), v.y()}; }

}  // namespace

bool VolumeGrid::empty() const { return !data_ || data_->bricks.maxDensity.empty(); }
BBox3 VolumeGrid::bounds() const { return data_ ? data_->bounds : BBox3{}; }
double VolumeGrid::voxelSize() const { return data_ ? data_->voxel : 1.0; }
float VolumeGrid::maxDensity() const { return data_ ? data_->maxDensity : 0.f; }
const VoxelBlocks* VolumeGrid::blocks() const { return data_ && data_->useBlocks ? &data_->blocks : nullptr; }
Vec3f VolumeGrid::indexOf(const Vec3f& p) const { return data_ ? data_->xf.point(p) : p; }
Vec3f VolumeGrid::worldOf(const Vec3f& q) const { return data_ ? data_->xf.worldPoint(q) : q; }
Vec3f VolumeGrid::indexDirectionOf(const Vec3f& d) const { return data_ ? data_->xf.direction(d) : d; }
const IndexTransform& VolumeGrid::indexTransform() const {
    static const IndexTransform identity;
    return data_ ? data_->xf : identity;
}
BBox3 VolumeGrid::footprint(float layerMeters) const {
    BBox3 out;
    if (empty()) return out;
    const BrickGrid& g = data_->bricks;
    const double top = data_->bounds.min.y + layerMeters;
    for (int k = 0; k < g.dims[2]; ++k)
        for (int j = 0; j < g.dims[1]; ++j)
            for (int i = 0; i < g.dims[0]; ++i) {
                if (!(g.at(i, j, k) > 0)) continue;
                BBox3 brick;
                for (int c = 0; c < 8; ++c) {
                    const int n[3] = {i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)};
                    float q[3];
                    for (int a = 0; a < 3; ++a) q[a] = float(g.originIndex[a] + n[a] * g.brickVoxels) - 0.5f;
                    const Vec3f w = data_->xf.worldPoint(Vec3f(q[0], q[1], q[2]));
                    brick.expand(Vec3{w.x, w.y, w.z});
                }
                if (brick.min.y <= top) {
                    out.expand(brick.min);
                    out.expand(brick.max);
                }
            }
    return out;
}

const BrickGrid& VolumeGrid::bricks() const {
    static const BrickGrid none;
    return data_ ? data_->bricks : none;
}

void VolumeGrid::spans(const Ray& ray, float tMin, float tMax, std::vector<Span>& out) const {
    out.clear();
    if (empty()) return;
    brickSpans(data_->bricks, data_->xf.point(ray.origin), data_->xf.direction(ray.dir), tMin, tMax, out);
}

struct VolumeGrid::Sampler::Impl {
    using Acc = nanovdb::FloatGrid::AccessorType;
    explicit Impl(const nanovdb::FloatGrid* grid) : acc(grid->getAccessor()), sampler(nanovdb::createSampler<1>(acc)) {}
    Acc acc;
    nanovdb::SampleFromVoxels<Acc, 1, true> sampler;
};

VolumeGrid::Sampler::Sampler(const VolumeGrid& field) {
    if (field.empty()) return;
    const VolumeGridData& d = *field.data_;
    xf_ = d.xf;
    if (d.useBlocks)
        blocks_ = &d.blocks;
    else
        impl_ = std::make_unique<Impl>(d.grid);
}
VolumeGrid::Sampler::~Sampler() = default;
VolumeGrid::Sampler::Sampler(Sampler&&) noexcept = default;

float VolumeGrid::Sampler::nanoSample(const Vec3f& p) {
    if (!impl_) return 0.f;
    const Vec3f q = xf_.point(p);
    return impl_->sampler(nanovdb::Vec3f(q.x, q.y, q.z));
}

Vec3f VelocityField::operator()(const Vec3f& p) const {
    const openvdb::tools::GridSampler<openvdb::Vec3SGrid, openvdb::tools::BoxSampler> s(*data_->grid);
    if (!data_->zUp) {
        const openvdb::Vec3s v = s.wsSample(openvdb::Vec3d(p.x, p.y, p.z));
        return {v.x(), v.y(), v.z()};
    }
    const openvdb::Vec3d v = renderFromZUp(s.wsSample(zUpFromRender(openvdb::Vec3d(p.x, p.y, p.z))));
    return {float(v.x()), float(v.y()), float(v.z())};
}

void ColourVolume::sampleRow(const Vec3f& p0, const Vec3f& dp, int n, Vec3f* out) const {
    const openvdb::Vec3SGrid& g = *data_->grid;
    const auto acc = g.getConstAccessor();
    const openvdb::tools::GridSampler<openvdb::Vec3SGrid::ConstAccessor, openvdb::tools::BoxSampler> s(acc, g.transform());
    for (int i = 0; i < n; ++i) {
        const Vec3f p = p0 + dp * float(i);
        openvdb::Vec3d w(p.x, p.y, p.z);
        if (data_->zUp) w = zUpFromRender(w);
        const openvdb::Vec3s v = s.wsSample(w);
        out[i] = Vec3f{v.x(), v.y(), v.z()};
    }
}

Vec3f ColourVolume::mean() const { return data_->mean; }
bool ColourVolume::isRadiance() const { return data_->radiance; }

BBox3 VelocityField::bounds() const {
    const openvdb::CoordBBox b = data_->grid->evalActiveVoxelBoundingBox();
    BBox3 out;
    if (b.empty()) return out;
    for (int c = 0; c < 8; ++c) {  // every corner: the transform may rotate
        const openvdb::Vec3d i((c & 1 ? b.max() : b.min()).x(), (c & 2 ? b.max() : b.min()).y(),
                               (c & 4 ? b.max() : b.min()).z());
        openvdb::Vec3d w = data_->grid->indexToWorld(i);
        if (data_->zUp) w = renderFromZUp(w);
        out.expand(Vec3{w.x(), w.y(), w.z()});
    }
    return out;
}

namespace {

void initOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

/// Refuses a truncated .vdb before OpenVDB reads it. OpenVDB does not check its reads: past the
/// end of a short file it takes garbage as string lengths (gigabytes of allocation, a
/// gigabyte-long error message). With a checking stream this walks the header and the grid
/// table as io::File::open does and requires every grid to end inside the file.
class VdbLayoutCheck : public openvdb::io::Archive {
public:
    void check(const std::string& path) {
        std::error_code ec;
        const uintmax_t size = std::filesystem::file_size(path, ec);
        std::ifstream is(path, std::ios::binary);
        if (ec || !is) return;  // io::File reports missing and unreadable files itself
        is.exceptions(std::ios::failbit | std::ios::badbit);
        try {
            readHeader(is);
            setFormatVersion(is);
            setLibraryVersion(is);
            setDataCompression(is);
            if (!inputHasGridOffsets()) return;
            openvdb::MetaMap().readMeta(is);
            const int32_t count = readGridCount(is);
            for (int32_t i = 0; i < count; ++i) {
                openvdb::io::GridDescriptor gd;
                gd.read(is);
                if (gd.getGridPos() <= 0 || gd.getEndPos() < gd.getGridPos() || uintmax_t(gd.getEndPos()) > size)
                    throw InputError(path + ": truncated or corrupt VDB: grid '" + gd.gridName() + "' ends at byte " +
                                     std::to_string(gd.getEndPos()) + ", the file has " + std::to_string(size) + " bytes");
                gd.seekToEnd(is);
            }
        } catch (const std::ios_base::failure&) {
            throw InputError(path + ": truncated or corrupt VDB: the file (" + std::to_string(size) +
                             " bytes) ends inside its header or grid table");
        }
    }
};

/// The grid's world <-> index map in the renderer's (Y-up) world, Z-up files turned upright.
/// Accepts any linear transform with cubic voxels and orthogonal axes (rotations, axis
/// permutations, mirrors); refuses frustum, non-uniform and sheared transforms.
IndexTransform indexTransformOf(const openvdb::GridBase& grid, bool zUp, const std::string& where) {
    const openvdb::math::Transform& xf = grid.transform();
    if (!xf.isLinear()) throw InputError(where + ": the transform is not linear (frustum grids are not supported)");
    const auto world = [&](const openvdb::Vec3d& q) {
        const openvdb::Vec3d w = xf.indexToWorld(q);
        return zUp ? renderFromZUp(w) : w;
    };
    const openvdb::Vec3d o = world(openvdb::Vec3d(0, 0, 0));
    openvdb::Vec3d axis[3];
    double len[3];
    for (int a = 0; a < 3; ++a) {
        openvdb::Vec3d e(0, 0, 0);
        e[a] = 1;
        axis[a] = world(e) - o;
        len[a] = axis[a].length();
    }
    if (!(len[0] > 0)) throw InputError(where + ": voxel size is zero");
    if (std::fabs(len[0] - len[1]) > 1e-6 * len[0] || std::fabs(len[0] - len[2]) > 1e-6 * len[0])
        throw InputError(where + ": voxels are not uniform (size " + std::to_string(len[0]) + " x " +
                         std::to_string(len[1]) + " x " + std::to_string(len[2]) +
                         " m); resample to a uniform voxel size");
    for (int a = 0; a < 3; ++a)
        for (int b = a + 1; b < 3; ++b)
            if (std::fabs(axis[a].dot(axis[b])) > 1e-6 * len[a] * len[b])
                throw InputError(where + ": the voxel transform is sheared (index axes " + std::to_string(a) + " and " +
                                 std::to_string(b) + " are not perpendicular); resample to an orthogonal grid");
    IndexTransform t;
    t.origin = Vec3f(float(o.x()), float(o.y()), float(o.z()));
    bool aligned = true;  // each index axis along its own world axis, pointing the same way
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
            aligned = aligned && (a == b ? axis[a][b] > 0 : std::fabs(axis[a][b]) <= 1e-9 * len[a]);
    if (aligned) {
        t.voxel = float(len[0]);
        t.invVoxel = float(1.0 / len[0]);
        return t;
    }
    // Row a of indexFromWorld is index axis a's world direction divided by the voxel size.
    t.rotated = true;
    t.voxel = float(len[0]);
    t.invVoxel = float(1.0 / len[0]);
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) t.rows[a][b] = float(axis[a][b] / (len[a] * len[a]));
    return t;
}

/// Raises the bound of every brick within one voxel of index box [b0, b1] (inclusive) to v: the
/// trilinear footprint of a voxel (or tile) of value v.
void raiseBricks(BrickGrid& g, const openvdb::Coord& b0, const openvdb::Coord& b1, float v) {
    const int B = g.brickVoxels;
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::max(0, (b0[a] - 1 - g.originIndex[a]) / B);
        hi[a] = std::min(g.dims[a] - 1, (b1[a] + 1 - g.originIndex[a]) / B);
    }
    for (int k = lo[2]; k <= hi[2]; ++k)
        for (int j = lo[1]; j <= hi[1]; ++j)
            for (int i = lo[0]; i <= hi[0]; ++i) {
                float& m = g.maxDensity[(size_t(k) * g.dims[1] + j) * g.dims[0] + i];
                m = std::max(m, v);
            }
}

/// One leaf's bound on the (at most 3 per axis) bricks its voxels' one-voxel footprints reach:
/// local[k][j][i] is the maximum over the voxels reaching brick first + (i, j, k). Same result
/// as visiting the voxels one by one through the tree iterator, without it or any division.
struct LeafBricks {
    int first[3] = {0, 0, 0};
    float local[3][3][3] = {};
    float max = 0;
};

LeafBricks leafBricks(const BrickGrid& g, const openvdb::FloatTree::LeafNodeType& leaf) {
    using Leaf = openvdb::FloatTree::LeafNodeType;
    static_assert(Leaf::DIM == 8, "brick footprint assumes 8^3 leaves");
    const int B = g.brickVoxels;
    const openvdb::Coord org = leaf.origin();
    LeafBricks r;
    int r0[3][8], r1[3][8];  // per axis and local coordinate: first and last brick reached
    for (int a = 0; a < 3; ++a) {
        r.first[a] = std::max(0, (org[a] - 1 - g.originIndex[a]) / B);
        for (int x = 0; x < 8; ++x) {
            r0[a][x] = std::max(0, (org[a] + x - 1 - g.originIndex[a]) / B) - r.first[a];
            r1[a][x] = std::min(g.dims[a] - 1, (org[a] + x + 1 - g.originIndex[a]) / B) - r.first[a];
        }
    }
    // Separable: every positive active value raises the bricks its one-voxel footprint reaches,
    // i.e. a max over a box per brick; taken along z (contiguous in the leaf), then y, then x.
    // Max is exact, so this equals raising brick by brick for every voxel.
    const float* values = leaf.buffer().data();
    const auto& mask = leaf.getValueMask();
    float mz[8][8][3] = {}, my[8][3][3] = {};  // [x][y][k], [x][j][k]
    for (int x = 0; x < 8; ++x) {
        const uint64_t word = mask.getWord<uint64_t>(openvdb::Index(x));
        if (!word) continue;
        for (int y = 0; y < 8; ++y)
            for (int z = 0; z < 8; ++z) {
                const float v = values[(x << 6) | (y << 3) | z];
                if (!((word >> ((y << 3) | z)) & 1u) || !(v > 0)) continue;
                r.max = std::max(r.max, v);
                for (int k = r0[2][z]; k <= r1[2][z]; ++k) mz[x][y][k] = std::max(mz[x][y][k], v);
            }
        for (int y = 0; y < 8; ++y)
            for (int j = r0[1][y]; j <= r1[1][y]; ++j)
                for (int k = 0; k < 3; ++k) my[x][j][k] = std::max(my[x][j][k], mz[x][y][k]);
    }
    for (int x = 0; x < 8; ++x)
        for (int i = r0[0][x]; i <= r1[0][x]; ++i)
            for (int j = 0; j < 3; ++j)
                for (int k = 0; k < 3; ++k) r.local[k][j][i] = std::max(r.local[k][j][i], my[x][j][k]);
    return r;
}

/// Bounds every brick from the grid's leaves (in parallel; max is order-independent, so the
/// result does not depend on the thread count); returns the largest leaf value.
float raiseLeafBricks(BrickGrid& g, const openvdb::FloatTree& tree) {
    std::vector<const openvdb::FloatTree::LeafNodeType*> leaves;
    leaves.reserve(tree.leafCount());
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) leaves.push_back(&*leaf);
    std::vector<LeafBricks> per(leaves.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t l = r.begin(); l < r.end(); ++l) per[l] = leafBricks(g, *leaves[l]);
    });
    float maxDensity = 0;
    for (const LeafBricks& lb : per) {
        maxDensity = std::max(maxDensity, lb.max);
        for (int k = 0; k < 3 && lb.first[2] + k < g.dims[2]; ++k)
            for (int j = 0; j < 3 && lb.first[1] + j < g.dims[1]; ++j)
                for (int i = 0; i < 3 && lb.first[0] + i < g.dims[0]; ++i) {
                    float& m = g.maxDensity[(size_t(lb.first[2] + k) * g.dims[1] + lb.first[1] + j) * g.dims[0] +
                                            lb.first[0] + i];
                    m = std::max(m, lb.local[k][j][i]);
                }
    }
    return maxDensity;
}

BrickGrid buildBricks(const openvdb::FloatGrid& grid, float& maxDensity) {
    BrickGrid g;
    maxDensity = 0;
    const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
    if (box.empty()) return g;
    const openvdb::Coord lo = box.min() - openvdb::Coord(1), hi = box.max() + openvdb::Coord(1);
    int B = 8;
    auto dimsFor = [&](int b, int a) { return (hi[a] - lo[a] + 1 + b - 1) / b; };
    while (double(dimsFor(B, 0)) * dimsFor(B, 1) * dimsFor(B, 2) > 16.0e6) B *= 2;
    g.brickVoxels = B;
    for (int a = 0; a < 3; ++a) {
        g.originIndex[a] = lo[a];
        g.dims[a] = dimsFor(B, a);
    }
    g.maxDensity.assign(size_t(g.dims[0]) * g.dims[1] * g.dims[2], 0.f);
    // Every active value raises the bound of each brick within one voxel of it (the trilinear
    // footprint), so bricks are conservative majorants. Leaves are visited as whole nodes;
    // active tiles (values above leaf level) one by one.
    maxDensity = raiseLeafBricks(g, grid.tree());
    auto tile = grid.cbeginValueOn();
    tile.setMaxDepth(openvdb::FloatGrid::ValueOnCIter::LEAF_DEPTH - 1);
    for (; tile; ++tile) {
        const float v = *tile;
        if (!(v > 0)) continue;
        maxDensity = std::max(maxDensity, v);
        openvdb::CoordBBox vb;
        tile.getBoundingBox(vb);
        raiseBricks(g, vb.min(), vb.max(), v);
    }
    if (maxDensity <= 0) g.maxDensity.clear();
    return g;
}

int floor8(int v) { return v >= 0 ? v & ~7 : -((-v + 7) & ~7); }

/// Copies the grid into dense 9^3 blocks (VoxelBlocks). False (and `b` untouched) when the block
/// table or the blocks would exceed the memory limits; the caller then samples through NanoVDB.
bool buildBlocks(const openvdb::FloatGrid& grid, VoxelBlocks& out) {
    using Leaf = openvdb::FloatTree::LeafNodeType;
    constexpr int P = VoxelBlocks::kPitch, N = VoxelBlocks::kVoxels;
    const openvdb::FloatTree& tree = grid.tree();
    const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
    if (box.empty()) return false;
    VoxelBlocks b;
    double entries = 1;
    for (int a = 0; a < 3; ++a) {
        // A voxel at a block's first index is also the apron of the block below it.
        b.origin[a] = floor8(box.min()[a] - 1);
        b.dims[a] = (floor8(box.max()[a]) - b.origin[a]) / 8 + 1;
        entries *= b.dims[a];
    }
    if (entries > 64.0e6) return false;  // 256 MB of table: a huge sparse domain, use NanoVDB
    const size_t nb = size_t(entries);
    auto blockIndex = [&](int bx, int by, int bz) { return (size_t(bz) * b.dims[1] + by) * b.dims[0] + bx; };
    // Which blocks hold a non-zero value: a leaf's own block, and the blocks below it whose apron
    // is the leaf's first layer (only when that layer has a non-zero value).
    std::vector<const Leaf*> leaves;
    leaves.reserve(tree.leafCount());
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) leaves.push_back(&*leaf);
    std::vector<uint8_t> reach(leaves.size(), 0);  // bit (dz*4 + dy*2 + dx): block - d is reached
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t l = r.begin(); l < r.end(); ++l) {
            const float* v = leaves[l]->buffer().data();
            uint8_t m = 0;
            for (int n = 0; n < 512; ++n) {
                if (v[n] == 0.f) continue;
                const int x = n >> 6, y = (n >> 3) & 7, z = n & 7;
                for (int d = 0; d < 8; ++d)
                    if ((!(d & 1) || x == 0) && (!(d & 2) || y == 0) && (!(d & 4) || z == 0)) m |= uint8_t(1u << d);
            }
            reach[l] = m;
        }
    });
    std::vector<uint8_t> needed(nb, 0);
    auto mark = [&](int bx, int by, int bz) {
        if (bx >= 0 && by >= 0 && bz >= 0 && bx < b.dims[0] && by < b.dims[1] && bz < b.dims[2])
            needed[blockIndex(bx, by, bz)] = 1;
    };
    for (size_t l = 0; l < leaves.size(); ++l) {
        const openvdb::Coord o = leaves[l]->origin();
        const int bx = (o.x() - b.origin[0]) / 8, by = (o.y() - b.origin[1]) / 8, bz = (o.z() - b.origin[2]) / 8;
        for (int d = 0; d < 8; ++d)
            if (reach[l] & (1u << d)) mark(bx - (d & 1), by - ((d >> 1) & 1), bz - ((d >> 2) & 1));
    }
    // Active tiles above leaf level (constant regions): every block they reach.
    auto tile = grid.cbeginValueOn();
    tile.setMaxDepth(openvdb::FloatGrid::ValueOnCIter::LEAF_DEPTH - 1);
    for (; tile; ++tile) {
        if (*tile == 0.f) continue;
        openvdb::CoordBBox tb;
        tile.getBoundingBox(tb);
        int lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::max(0, (floor8(tb.min()[a] - 1) - b.origin[a]) / 8);
            hi[a] = std::min(b.dims[a] - 1, (floor8(tb.max()[a]) - b.origin[a]) / 8);
        }
        for (int z = lo[2]; z <= hi[2]; ++z)
            for (int y = lo[1]; y <= hi[1]; ++y)
                for (int x = lo[0]; x <= hi[0]; ++x) needed[blockIndex(x, y, z)] = 1;
    }
    b.slot.assign(nb, -1);
    std::vector<openvdb::Coord> origins;  // first voxel of each slot's block
    for (int z = 0; z < b.dims[2]; ++z)
        for (int y = 0; y < b.dims[1]; ++y)
            for (int x = 0; x < b.dims[0]; ++x)
                if (needed[blockIndex(x, y, z)]) {
                    b.slot[blockIndex(x, y, z)] = int32_t(origins.size());
                    origins.emplace_back(b.origin[0] + 8 * x, b.origin[1] + 8 * y, b.origin[2] + 8 * z);
                }
    if (double(origins.size()) * N * sizeof(float) > 8.0e9) return false;
    b.values.resize(origins.size() * N);  // zeros from the allocator; the fill writes every voxel
    // Fill each block from the (up to) eight leaves its 9^3 voxels come from; a missing leaf is a
    // tile or the background, one value for its whole part.
    tbb::parallel_for(tbb::blocked_range<size_t>(0, origins.size(), 16), [&](const tbb::blocked_range<size_t>& r) {
        openvdb::tree::ValueAccessor<const openvdb::FloatTree> acc(tree);
        for (size_t s = r.begin(); s < r.end(); ++s) {
            float* dst = b.values.data() + s * N;
            for (int d = 0; d < 8; ++d) {
                const int dx = d & 1, dy = (d >> 1) & 1, dz = (d >> 2) & 1;
                const openvdb::Coord src = origins[s] + openvdb::Coord(8 * dx, 8 * dy, 8 * dz);
                const int x0 = 8 * dx, x1 = dx ? 9 : 8, y0 = 8 * dy, y1 = dy ? 9 : 8, z0 = 8 * dz, z1 = dz ? 9 : 8;
                const Leaf* leaf = acc.probeConstLeaf(src);
                const float fill = leaf ? 0.f : acc.getValue(src);
                for (int z = z0; z < z1; ++z)
                    for (int y = y0; y < y1; ++y)
                        for (int x = x0; x < x1; ++x)
                            dst[(z * P + y) * P + x] =
                                leaf ? leaf->buffer().data()[((x - x0) << 6) | ((y - y0) << 3) | (z - z0)] : fill;
            }
        }
    });
    b.buildCoarse();
    out = std::move(b);
    return true;
}

std::string gridList(const openvdb::GridPtrVec& grids) {
    std::string s;
    for (const auto& gp : grids) s += (s.empty() ? "" : ", ") + gp->getName() + " (" + gp->valueType() + ")";
    return s.empty() ? "none" : s;
}

openvdb::FloatGrid::Ptr asFloatGrid(const openvdb::GridBase::Ptr& base, const std::string& where) {
    if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) return f;
    if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(base)) {
        auto f = openvdb::FloatGrid::create(openvdb::FloatTree::Ptr(new openvdb::FloatTree(d->tree())));
        f->setTransform(d->transform().copy());
        f->setName(d->getName());
        return f;
    }
    throw InputError(where + " is a " + base->valueType() + " grid; expected a float fog volume");
}

/// The renderer reads density: a level set (a signed distance field, negative inside) would
/// render as fog of its narrow band's distances, a shell of wrong density, without a word.
void refuseLevelSet(const std::string& where, bool levelSet) {
    if (levelSet)
        throw InputError(where + " is a level set (grid class 'level set': signed distances to a surface), "
                         "not a density; expected a fog volume (grid class 'fog volume' or 'unknown'): convert it "
                         "first (OpenVDB tools::sdfToFogVolume, Houdini's Convert VDB to Fog Volume)");
}

/// Loads every delay-loaded leaf buffer of `tree` now, in parallel (each leaf decompresses its
/// own values under its own lock).
template <class TreeT>
void loadAllLeaves(const TreeT& tree) {
    openvdb::tree::LeafManager<const TreeT> leaves(tree);
    leaves.foreach([](const typename TreeT::LeafNodeType& leaf, size_t) { (void)leaf.buffer().data(); });
}

/// A velocity field over `vel`, wholly loaded. Throws InputError for a transform the renderer
/// cannot take (see indexTransformOf).
VelocityField velocityField(const openvdb::Vec3SGrid::Ptr& vel, bool zUp, const std::string& where) {
    indexTransformOf(*vel, zUp, where);
    loadAllLeaves(vel->tree());
    auto vd = std::make_shared<VelocityFieldData>();
    vd->grid = vel;
    vd->zUp = zUp;
    return VelocityField(vd);
}

/// The Vec3 grid `name` of an open file; null when `name` is empty, absent or not a Vec3f grid.
openvdb::Vec3SGrid::Ptr readVec3Grid(openvdb::io::File& file, const std::string& name) {
    if (name.empty() || !file.hasGrid(name)) return nullptr;
    return openvdb::gridPtrCast<openvdb::Vec3SGrid>(file.readGrid(name));
}

/// The colour grid `name` of an open file (wholly loaded, its mean over active voxels), or none
/// when `name` is empty, absent or not a Vec3f grid.
std::optional<ColourVolume> readColour(openvdb::io::File& file, const std::string& path, const std::string& name,
                                       bool zUp) {
    const openvdb::Vec3SGrid::Ptr grid = readVec3Grid(file, name);
    if (!grid) return std::nullopt;
    indexTransformOf(*grid, zUp, path + " grid '" + name + "'");
    loadAllLeaves(grid->tree());
    auto d = std::make_shared<ColourVolumeData>();
    double sum[3] = {0, 0, 0};
    size_t count = 0;
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        const openvdb::Vec3s v = *it;
        for (int a = 0; a < 3; ++a) sum[a] += v[a];
        ++count;  // tiles are rare in Cd (the cache bakes voxels); a tile counts once
    }
    if (count == 0) return std::nullopt;
    d->grid = grid;
    d->zUp = zUp;
    if (const auto role = grid->getMetadata<openvdb::StringMetadata>(kColourRoleMeta))
        d->radiance = role->value() == kColourRoleRadiance;
    d->mean = Vec3f{float(sum[0] / double(count)), float(sum[1] / double(count)), float(sum[2] / double(count))};
    return ColourVolume(d);
}

/// The wind grid `name` of an open file, or none when `name` is empty, absent or not a Vec3f grid.
std::optional<VelocityField> readVelocity(openvdb::io::File& file, const std::string& path, const std::string& name,
                                          bool zUp) {
    const openvdb::Vec3SGrid::Ptr vel = readVec3Grid(file, name);
    if (!vel) return std::nullopt;
    return velocityField(vel, zUp, path + " grid '" + name + "'");
}

std::shared_ptr<VolumeGridData> makeDensityData(const openvdb::FloatGrid::Ptr& grid, const IndexTransform& xf,
                                                  VolumeSampler sampler) {
    auto data = std::make_shared<VolumeGridData>();
    data->voxel = xf.voxel;
    data->xf = xf;
    data->bricks = buildBricks(*grid, data->maxDensity);
    if (data->bricks.maxDensity.empty()) return data;
    if (sampler != VolumeSampler::NanoVdb) data->useBlocks = buildBlocks(*grid, data->blocks);
    if (!data->useBlocks) {
        if (sampler == VolumeSampler::Blocks)
            throw ResourceError("grid '" + grid->getName() + "' is too large for dense blocks; use the NanoVDB sampler");
        // No NanoVDB statistics or checksum: the sampler needs neither, and the bricks above
        // already bound the density.
        data->handle = nanovdb::openToNanoVDB(*grid, nanovdb::StatsMode::Disable, nanovdb::ChecksumMode::Disable);
        data->grid = data->handle.grid<float>();
        if (!data->grid) throw InternalError("NanoVDB conversion of " + grid->getName() + " failed");
    }
    // The world box of the occupied bricks: all eight corners, the transform may rotate.
    const BrickGrid& b = data->bricks;
    for (int c = 0; c < 8; ++c) {
        float idx[3];
        for (int a = 0; a < 3; ++a) {
            const int n = (c >> a) & 1 ? b.dims[a] : 0;
            idx[a] = float(b.originIndex[a] - 0.5 + double(n) * b.brickVoxels);
        }
        if (!xf.rotated) {  // axis-aligned: the scale-only arithmetic, in double
            const Vec3 o{xf.origin.x, xf.origin.y, xf.origin.z};
            data->bounds.expand(o + Vec3{idx[0], idx[1], idx[2]} * data->voxel);
            continue;
        }
        const Vec3f w = xf.worldPoint(Vec3f(idx[0], idx[1], idx[2]));
        data->bounds.expand(Vec3{w.x, w.y, w.z});
    }
    return data;
}

/// The grid to render when `gridName` is empty: `density` whatever its type (one of another type
/// is refused by name, never passed over for another grid), else the first float grid. `grids`
/// are (name, is a float or double grid) pairs in file order.
std::string chooseDensityGrid(const std::vector<std::pair<std::string, bool>>& grids) {
    for (const auto& grid : grids)
        if (grid.first == "density") return grid.first;
    for (const auto& [name, isFloat] : grids)
        if (isFloat) return name;
    return "";
}

bool zUpFor(VolumeUp up, const openvdb::MetaMap* fileMeta) {
    if (up != VolumeUp::Auto) return up == VolumeUp::Z;
    if (!fileMeta) return false;
    const auto axis = fileMeta->getMetadata<openvdb::StringMetadata>("up_axis");
    return axis && (axis->value() == "z" || axis->value() == "Z");
}

/// True when `path` starts with NanoVDB's magic number ("NanoVDB0").
bool isNanoVdbFile(const std::string& path) {
    std::ifstream is(path, std::ios::binary);
    uint64_t magic = 0;
    return is.read(reinterpret_cast<char*>(&magic), sizeof magic) && magic == NANOVDB_MAGIC_NUMBER;
}

/// A NanoVDB file's grids, read once it is checked: nanovdb::io trusts the sizes in the file, so
/// a corrupt one could ask for any amount of memory or read past its end.
/// Refuses a NanoVDB file whose grids need more bytes than it has (reads only the grid table).
void checkNanoVdbSize(const std::string& path) {
    std::error_code ec;
    const uintmax_t size = std::filesystem::file_size(path, ec);
    uintmax_t total = 0;
    for (const nanovdb::io::GridMetaData& m : nanovdb::io::readGridMetaData(path)) total += m.gridSize;
    if (ec || total > size)
        throw InputError(path + ": truncated or corrupt NanoVDB file: its grids need " + std::to_string(total) +
                         " bytes, the file has " + std::to_string(size));
}

std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> readNanoVdbFile(const std::string& path) {
    try {
        checkNanoVdbSize(path);
        return nanovdb::io::readGrids<nanovdb::HostBuffer>(path);
    } catch (const InputError&) {
        throw;
    } catch (const std::exception& e) {
        throw InputError(path + ": cannot read NanoVDB file: " + e.what());
    }
}

std::string nanoGridList(const std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>>& handles) {
    std::string s;
    for (const auto& h : handles)
        if (const nanovdb::GridMetaData* m = h.gridMetaData())
            s += (s.empty() ? "" : ", ") + std::string(m->shortGridName()) + " (" + nanovdb::toStr(m->gridType()) + ")";
    return s.empty() ? "none" : s;
}

/// nanovdb::nanoToOpenVDB with the grid's transform taken from the NanoVDB grid's own map: the
/// conversion of OpenVDB 10 transposes the map's rotation, so a Z-up grid came back upside down.
template <class NanoGridT>
openvdb::GridBase::Ptr openVdbGridOf(const NanoGridT& nano) {
    openvdb::GridBase::Ptr grid = nanovdb::nanoToOpenVDB(nano);
    // OpenVDB transforms row vectors: world = index * M, row a is index axis a, row 3 the origin.
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    const nanovdb::Vec3d o = nano.indexToWorld(nanovdb::Vec3d(0, 0, 0));
    for (int a = 0; a < 3; ++a) {
        nanovdb::Vec3d e(0, 0, 0);
        e[a] = 1;
        const nanovdb::Vec3d w = nano.indexToWorld(e) - o;
        for (int b = 0; b < 3; ++b) m(a, b) = w[b];
    }
    for (int b = 0; b < 3; ++b) m(3, b) = o[b];
    grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
    return grid;
}

/// VolumeUp::Auto for a NanoVDB grid, whose file holds no metadata: our Z-up cache turns index Y
/// onto world +Z in every grid's map (`cache --up z --nvdb`), which says Z up; with an axis-aligned
/// map the up_axis of the .vdb our cache writes beside it decides; without one it cannot be
/// known, so it is read Y up with a warning (once) naming --vdb-up.
template <class NanoGridT>
bool nanoZUp(const NanoGridT& grid, const std::string& path) {
    const nanovdb::Vec3d o = grid.indexToWorld(nanovdb::Vec3d(0, 0, 0));
    const nanovdb::Vec3d y = grid.indexToWorld(nanovdb::Vec3d(0, 1, 0)) - o;
    const double len = std::sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
    if (len > 0 && y[2] > 0.99 * len) return true;
    const fs::path beside = fs::path(path).replace_extension(".vdb");
    std::error_code ec;
    if (fs::path(path).extension() == ".nvdb" && fs::exists(beside, ec)) {
        try {
            openvdb::io::File file(beside.string());
            file.open(false);
            const openvdb::MetaMap::Ptr meta = file.getMetadata();
            file.close();
            if (meta && meta->getMetadata<openvdb::StringMetadata>("up_axis")) return zUpFor(VolumeUp::Auto, meta.get());
        } catch (const openvdb::Exception&) {
            // An unreadable neighbour says nothing: fall through to the warning.
        }
    }
    static std::atomic<bool> warned{false};
    if (!warned.exchange(true))
        logWarn(path + ": a NanoVDB file records no up axis and its grids' maps are not turned Z up; rendering it "
                "Y up (render.medium.vdb_up / --vdb-up z for a Z-up file)");
    return false;
}

/// loadVdbFrame for a NanoVDB file: the grids converted to OpenVDB ones, then as a .vdb. The file
/// holds no file-level metadata: VolumeUp::Auto reads the up axis from the density grid's map.
VdbFrame loadNanoVdbFrame(const std::string& path, const std::string& gridName, const std::string& velocityName,
                          VolumeSampler sampler, VolumeUp up) {
    using clock = std::chrono::steady_clock;
    const auto start = clock::now();
    const auto handles = readNanoVdbFile(path);
    std::vector<std::pair<std::string, bool>> grids;
    for (const auto& h : handles) {
        const nanovdb::GridMetaData* m = h.gridMetaData();
        grids.emplace_back(m ? m->shortGridName() : "",
                           m && (m->gridType() == nanovdb::GridType::Float || m->gridType() == nanovdb::GridType::Double));
    }
    const std::string chosen = gridName.empty() ? chooseDensityGrid(grids) : gridName;
    if (chosen.empty()) throw InputError(path + ": no float grid to render (grids: " + nanoGridList(handles) + ")");
    const std::string where = path + " grid '" + chosen + "'";
    bool zUp = zUpFor(up, nullptr);
    if (up == VolumeUp::Auto)
        for (size_t i = 0; i < handles.size(); ++i)
            if (grids[i].first == chosen) {
                if (const auto* g = handles[i].grid<float>()) zUp = nanoZUp(*g, path);
                else if (const auto* d = handles[i].grid<double>()) zUp = nanoZUp(*d, path);
                break;
            }
    VdbFrame frame;
    frame.file = path;
    frame.densityGrid = chosen;
    bool found = false;
    for (size_t i = 0; i < handles.size(); ++i) {
        if (grids[i].first == chosen && !found) {
            const auto* nanoFloat = handles[i].grid<float>();
            const auto* nanoDouble = handles[i].grid<double>();
            if (!nanoFloat && !nanoDouble)
                throw InputError(where + " is a " + std::string(nanovdb::toStr(handles[i].gridMetaData()->gridType())) +
                                 " grid; expected a float fog volume");
            refuseLevelSet(where, handles[i].gridMetaData()->gridClass() == nanovdb::GridClass::LevelSet);
            openvdb::FloatGrid::Ptr grid =
                asFloatGrid(nanoFloat ? openVdbGridOf(*nanoFloat) : openVdbGridOf(*nanoDouble), where);
            const IndexTransform xf = indexTransformOf(*grid, zUp, where);
            const auto read = clock::now();
            frame.density = VolumeGrid(makeDensityData(grid, xf, sampler));
            frame.framing = frame.density.bounds();  // a .nvdb records no framing box
            frame.readSeconds = std::chrono::duration<double>(read - start).count();
            frame.prepareSeconds = std::chrono::duration<double>(clock::now() - read).count();
            found = true;
        } else if (!velocityName.empty() && grids[i].first == velocityName && !frame.velocity) {
            if (const auto* v = handles[i].grid<nanovdb::Vec3f>())
                frame.velocity = velocityField(openvdb::gridPtrCast<openvdb::Vec3SGrid>(openVdbGridOf(*v)), zUp,
                                               path + " grid '" + velocityName + "'");
        }
    }
    if (!found) throw InputError(path + ": no grid named '" + chosen + "' (grids: " + nanoGridList(handles) + ")");
    return frame;
}

}  // namespace

double densityScaleHintOf(const std::string& path, const std::string& gridName) {
    initOpenVdb();
    // A .nvdb carries no file metadata: the .vdb our cache writes beside it (cache --nvdb) has it.
    if (path.size() > 5 && path.compare(path.size() - 5, 5, ".nvdb") == 0) {
        const std::string vdb = path.substr(0, path.size() - 5) + ".vdb";
        std::error_code ec;
        return fs::exists(vdb, ec) ? densityScaleHintOf(vdb, gridName) : 0.0;
    }
    try {
        VdbLayoutCheck().check(path);
        openvdb::io::File file(path);
        file.setCopyMaxBytes(0);
        file.open();
        double hint = 0;
        const std::string name = gridName.empty() ? "density" : gridName;
        if (file.hasGrid(name)) {
            const openvdb::GridBase::Ptr g = file.readGridMetadata(name);
            if (const auto m = g->getMetadata<openvdb::DoubleMetadata>("density_scale_hint")) hint = m->value();
        }
        file.close();
        return hint;
    } catch (const openvdb::Exception& e) {
        throw InputError(path + ": cannot read VDB: " + std::string(e.what()).substr(0, 300));
    }
}

VdbFileInfo vdbFileInfo(const std::string& path) {
    initOpenVdb();
    try {
        VdbLayoutCheck().check(path);
        openvdb::io::File file(path);
        file.setCopyMaxBytes(0);
        file.open();
        VdbFileInfo info;
        const openvdb::GridPtrVecPtr grids = file.readAllGridMetadata();  // held: the loop borrows its vector
        for (const openvdb::GridBase::Ptr& g : *grids) {
            info.grids.push_back(g->getName());
            if (const auto role = g->getMetadata<openvdb::StringMetadata>(kColourRoleMeta);
                role && role->value() == kColourRoleRadiance)
                info.radianceGrids.push_back(g->getName());
        }
        const openvdb::MetaMap::Ptr meta = file.getMetadata();
        info.zUp = zUpFor(VolumeUp::Auto, meta.get());
        file.close();
        return info;
    } catch (const openvdb::Exception& e) {
        throw InputError(path + ": cannot read VDB: " + std::string(e.what()).substr(0, 300));
    }
}

VdbFrame loadVdbFrame(const std::string& path, const std::string& gridName,
                      const std::string& velocityName, VolumeSampler sampler, VolumeUp up,
                      const std::string& colourName) {
    initOpenVdb();
    if (isNanoVdbFile(path)) return loadNanoVdbFrame(path, gridName, velocityName, sampler, up);
    using clock = std::chrono::steady_clock;
    const auto start = clock::now();
    VdbFrame frame;
    frame.file = path;
    try {
        VdbLayoutCheck().check(path);
        openvdb::io::File file(path);
        // Delayed loading straight from the mapped file: by default OpenVDB first copies any file
        // under 500 MB to a private temporary (most of a frame's read time). The copy
        // guards against the file changing while leaves load; caches written to a temporary name
        // and renamed (ours, Houdini's) keep the frame a mapping opened, and every leaf is loaded
        // before this function returns (the bricks read them all, in parallel; the velocity grid
        // is touched below), so nothing reads the mapping afterwards.
        file.setCopyMaxBytes(0);
        file.open();
        const openvdb::GridPtrVecPtr meta = file.readAllGridMetadata();
        std::vector<std::pair<std::string, bool>> grids;
        for (const auto& g : *meta)
            grids.emplace_back(g->getName(), g->isType<openvdb::FloatGrid>() || g->isType<openvdb::DoubleGrid>());
        std::string chosen = gridName;
        if (chosen.empty()) {
            chosen = chooseDensityGrid(grids);
            if (chosen.empty())
                throw InputError(path + ": no float grid to render (grids: " + gridList(*meta) + ")");
        } else if (!file.hasGrid(chosen)) {
            throw InputError(path + ": no grid named '" + chosen + "' (grids: " + gridList(*meta) + ")");
        }
        const bool zUp = zUpFor(up, file.getMetadata().get());
        const std::string where = path + " grid '" + chosen + "'";
        const auto chosenMeta = std::find_if(meta->begin(), meta->end(), [&](const openvdb::GridBase::Ptr& g) {
            return g->getName() == chosen;
        });
        if (chosenMeta != meta->end()) {
            if (!(*chosenMeta)->isType<openvdb::FloatGrid>() && !(*chosenMeta)->isType<openvdb::DoubleGrid>())
                throw InputError(where + " is a " + (*chosenMeta)->valueType() + " grid; expected a float fog volume");
            refuseLevelSet(where, (*chosenMeta)->getGridClass() == openvdb::GRID_LEVEL_SET);
        }
        openvdb::FloatGrid::Ptr grid = asFloatGrid(file.readGrid(chosen), where);
        const IndexTransform xf = indexTransformOf(*grid, zUp, where);
        frame.densityGrid = chosen;
        const auto read = clock::now();
        frame.density = VolumeGrid(makeDensityData(grid, xf, sampler));
        const auto prepared = clock::now();
        frame.readSeconds = std::chrono::duration<double>(read - start).count();
        frame.prepareSeconds = std::chrono::duration<double>(prepared - read).count();
        frame.velocity = readVelocity(file, path, velocityName, zUp);
        frame.colour = readColour(file, path, colourName, zUp);
        frame.framing = frame.density.bounds();
        const openvdb::MetaMap::Ptr fileMeta = file.getMetadata();
        if (const auto m = fileMeta->getMetadata<openvdb::StringMetadata>("volume")) frame.layer = m->value();
        if (const auto m = fileMeta->getMetadata<openvdb::StringMetadata>("plate_gain"))
            frame.plateGain = m->value();
        const auto lo = fileMeta->getMetadata<openvdb::Vec3DMetadata>("frame_bounds_min");
        const auto hi = fileMeta->getMetadata<openvdb::Vec3DMetadata>("frame_bounds_max");
        if (lo && hi) {  // in the file's axes
            frame.framing = BBox3{};
            for (const openvdb::Vec3d& corner : {lo->value(), hi->value()}) {
                const openvdb::Vec3d w = zUp ? renderFromZUp(corner) : corner;
                frame.framing.expand(Vec3{w.x(), w.y(), w.z()});
            }
        }
        // Our caches' optical calibration (tornado:density_scale_hint: the density scale that
        // makes the funnel's wall 3 optical depths thick at unit extinction).
        if (const auto hint = grid->getMetadata<openvdb::DoubleMetadata>("density_scale_hint"))
            frame.densityScaleHint = hint->value();
        file.close();
    } catch (const openvdb::Exception& e) {
        // Corrupt files can put garbage strings into OpenVDB's messages: keep the start.
        const std::string what = e.what();
        throw InputError(path + ": cannot read VDB: " + (what.size() > 300 ? what.substr(0, 300) + "..." : what));
    }
    return frame;
}

std::string vdbFileProblem(const std::string& path) {
    initOpenVdb();
    try {
        if (isNanoVdbFile(path)) checkNanoVdbSize(path);
        else VdbLayoutCheck().check(path);
        return "";
    } catch (const InputError& e) {
        return e.what();
    } catch (const openvdb::Exception& e) {
        return path + ": cannot read VDB: " + std::string(e.what()).substr(0, 200);
    } catch (const std::exception& e) {
        return path + ": cannot read NanoVDB file: " + std::string(e.what()).substr(0, 200);
    }
}

std::optional<VelocityField> loadVelocityField(const std::string& path, const std::string& velocityName,
                                               VolumeUp up) {
    initOpenVdb();
    if (isNanoVdbFile(path)) {
        if (velocityName.empty()) return std::nullopt;
        for (const auto& h : readNanoVdbFile(path))
            if (const auto* v = h.grid<nanovdb::Vec3f>(); v && v->gridName() == velocityName)
                return velocityField(openvdb::gridPtrCast<openvdb::Vec3SGrid>(openVdbGridOf(*v)),
                                     up == VolumeUp::Auto ? nanoZUp(*v, path) : zUpFor(up, nullptr),
                                     path + " grid '" + velocityName + "'");
        return std::nullopt;
    }
    try {
        openvdb::io::File file(path);
        file.setCopyMaxBytes(0);  // as loadVdbFrame: no private copy of the file
        file.open();
        std::optional<VelocityField> velocity =
            readVelocity(file, path, velocityName, zUpFor(up, file.getMetadata().get()));
        file.close();
        return velocity;
    } catch (const openvdb::Exception& e) {
        throw InputError(path + ": cannot read VDB: " + e.what());
    }
}

}  // namespace tornado::render
