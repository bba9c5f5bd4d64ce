// The one translation unit that includes OpenVDB/NanoVDB (STYLE.md: heavy dependencies sit
// behind one module): bakes FunnelDensity/WindField into grids and writes .vdb/.nvdb frames.
#include "tornado/vdb/vdb_cache.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/Prune.h>
#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>
#include <tbb/parallel_for.h>
#include <tbb/task_group.h>
#include <xmmintrin.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/interrupt.h"
#include "tornado/core/log.h"
#include "tornado/fields/density_source.h"
#include "tornado/fields/funnel_density.h"
#include "tornado/fields/wind_model.h"
#include "tornado/shape/shape_export.h"

namespace tornado {

using openvdb::Coord;
using openvdb::Index;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using VecLeaf = openvdb::Vec3STree::LeafNodeType;

struct BakedFrame::Impl {
    openvdb::FloatGrid::Ptr density;   // the funnel's volume (kFunnelVolume)
    openvdb::Vec3SGrid::Ptr vel;
    openvdb::Vec3SGrid::Ptr colour;    // Cd, when the cache was given a colour field
    /// The volume layers': name, density and colour at their own voxel size.
    struct Extra {
        std::string name;
        openvdb::FloatGrid::Ptr density;
        openvdb::Vec3SGrid::Ptr colour;
    };
    std::vector<Extra> extras;
    BBox3 frameBounds;  // the union of the main volume's sources' bounds (baked Y-up world)
    size_t evaluated = 0;
    double seconds = 0;
};

BakedFrame::BakedFrame() : impl_(std::make_unique<Impl>()) {}
BakedFrame::~BakedFrame() = default;
BakedFrame::BakedFrame(BakedFrame&&) noexcept = default;
BakedFrame& BakedFrame::operator=(BakedFrame&&) noexcept = default;
size_t BakedFrame::densityActiveVoxels() const { return impl_->density ? impl_->density->activeVoxelCount() : 0; }
size_t BakedFrame::velActiveVoxels() const { return impl_->vel ? impl_->vel->activeVoxelCount() : 0; }
size_t BakedFrame::evaluatedVoxels() const { return impl_->evaluated; }
size_t BakedFrame::memoryBytes() const {
    size_t bytes = (impl_->density ? impl_->density->memUsage() : 0) + (impl_->vel ? impl_->vel->memUsage() : 0) +
                   (impl_->colour ? impl_->colour->memUsage() : 0);
    for (const Impl::Extra& e : impl_->extras)
        bytes += (e.density ? e.density->memUsage() : 0) + (e.colour ? e.colour->memUsage() : 0);
    return bytes;
}
std::vector<std::string> BakedFrame::extraVolumes() const {
    std::vector<std::string> names;
    for (const Impl::Extra& e : impl_->extras) names.push_back(e.name);
    return names;
}
size_t BakedFrame::extraActiveVoxels(const std::string& volume) const {
    for (const Impl::Extra& e : impl_->extras)
        if (e.name == volume) return e.density ? e.density->activeVoxelCount() : 0;
    return 0;
}

BBox3 BakedFrame::densityWorldBounds() const {
    BBox3 box;
    if (!impl_->density || impl_->density->activeVoxelCount() == 0) return box;
    const openvdb::CoordBBox b = impl_->density->evalActiveVoxelBoundingBox();
    const double vs = impl_->density->voxelSize()[0];
    // Index space is baked Y-up whatever the file's up axis; voxel extents included.
    box.expand(Vec3{(b.min().x() - 0.5) * vs, (b.min().y() - 0.5) * vs, (b.min().z() - 0.5) * vs});
    box.expand(Vec3{(b.max().x() + 0.5) * vs, (b.max().y() + 0.5) * vs, (b.max().z() + 0.5) * vs});
    return box;
}

double treeNodeBytes(const BBox3& box, double voxel, bool vector) {
    if (box.empty() || !(voxel > 0)) return 0;
    // Nodes of `span` voxels a side the box's index range meets.
    const auto nodes = [&](double span) {
        const double w = voxel * span;
        return (std::floor(box.max.x / w) - std::floor(box.min.x / w) + 1) *
               (std::floor(box.max.y / w) - std::floor(box.min.y / w) + 1) *
               (std::floor(box.max.z / w) - std::floor(box.min.z / w) + 1);
    };
    using Upper = openvdb::FloatTree::RootNodeType::ChildNodeType;  // 32^3 children, 4096 voxels a side
    using Lower = Upper::ChildNodeType;                             // 16^3 children, 128 voxels a side
    using UpperV = openvdb::Vec3STree::RootNodeType::ChildNodeType;
    using LowerV = UpperV::ChildNodeType;
    return vector ? nodes(UpperV::DIM) * double(sizeof(UpperV)) + nodes(LowerV::DIM) * double(sizeof(LowerV))
                  : nodes(Upper::DIM) * double(sizeof(Upper)) + nodes(Lower::DIM) * double(sizeof(Lower));
}

namespace {

constexpr double kPi = 3.14159265358979323846;

void initOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

/// Uniform transform; for Z-up files a +90 degree turn about X maps baked Y-up to Z-up.
openvdb::math::Transform::Ptr makeTransform(double voxel, UpAxis up) {
    auto xf = openvdb::math::Transform::createLinearTransform(voxel);
    if (up == UpAxis::Z) {
        xf->postRotate(kPi / 2, openvdb::math::X_AXIS);
        const openvdb::Vec3d w = xf->indexToWorld(openvdb::Vec3d(0, 1, 0));
        TORNADO_CHECK(w.z() > 0.99 * voxel && std::abs(w.y()) < 1e-6 * voxel);
    }
    return xf;
}

/// A baked Y-up vector in the file's axes: (x, y, z) -> (x, -z, y) for Z-up.
inline openvdb::Vec3s toFileAxes(const Vec3& v, UpAxis up) {
    return up == UpAxis::Z ? openvdb::Vec3s(float(v.x), float(-v.z), float(v.y))
                           : openvdb::Vec3s(float(v.x), float(v.y), float(v.z));
}

int floorDiv(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

void checkBudget(const CacheOptions& o, const FrameContext& ctx, double bytes, const char* how) {
    const double budget = o.memoryBudgetGB * 1e9;  // decimal GB, as every other budget
    if (bytes <= budget) return;
    char vs[32];
    std::snprintf(vs, sizeof vs, "%g", o.voxelSizeMeters);
    throw ResourceError(overBudgetMessage("frame " + std::to_string(ctx.frame), bytes, budget,
                                          std::string(" for its grids (") + how + ", voxel size " + vs + " m)",
                                          "; use a larger --voxel-size or raise --memory-budget-gb"));
}

/// The density leaves of every source at voxel size vs: the union of their candidate leaves (in
/// first-listed order), each filled by the sources that list it and summed; voxels at or above
/// the cutoff become active, the others stay 0. Leaves are baked in parallel into nodes of their
/// own and only those with active voxels join the tree (in order): the tree does not depend on
/// the thread count.
/// The union of the bakers' candidate leaves, in first-listed order, and per leaf the bakers that
/// list it (left empty with one baker: it lists them all).
void candidateUnion(const std::vector<std::unique_ptr<SourceBaker>>& bakers, std::vector<LeafOrigin>& leaves,
                    std::vector<std::vector<int>>& owners) {
    if (bakers.size() == 1) {
        leaves = bakers[0]->candidateLeaves();
        return;
    }
    std::map<std::array<int, 3>, size_t> index;
    for (size_t b = 0; b < bakers.size(); ++b)
        for (const LeafOrigin& l : bakers[b]->candidateLeaves()) {
            const auto [it, added] = index.emplace(std::array<int, 3>{l.x, l.y, l.z}, leaves.size());
            if (added) {
                leaves.push_back(l);
                owners.emplace_back();
            }
            owners[it->second].push_back(int(b));
        }
}

/// Leaf `i`'s summed density from the bakers that list it (candidateUnion's owners).
void addCandidate(const std::vector<std::unique_ptr<SourceBaker>>& bakers, const std::vector<LeafOrigin>& leaves,
                  const std::vector<std::vector<int>>& owners, size_t i, float* values) {
    if (owners.empty()) {
        bakers[0]->addLeaf(leaves[i], values);
    } else {
        for (int b : owners[i]) bakers[size_t(b)]->addLeaf(leaves[i], values);
    }
}

/// The density below which volume `volume`'s voxels stay inactive: the least its sources ask for.
float volumeCutoff(const std::vector<std::unique_ptr<DensitySource>>& sources, const std::string& volume,
                   const CacheOptions& o) {
    double c = -1;
    for (const auto& s : sources)
        if (s->volume() == volume) {
            const double own = s->densityCutoff(o.density.cutoff);
            c = c < 0 ? own : std::min(c, own);
        }
    return float(c < 0 ? o.density.cutoff : c);
}

size_t bakeDensity(openvdb::FloatTree& tree, const std::vector<std::unique_ptr<SourceBaker>>& bakers,
                   const CacheOptions& o, const FrameContext& ctx, bool withVelocity, float cutoff) {
    std::vector<LeafOrigin> leaves;
    std::vector<std::vector<int>> owners;  // per leaf: the bakers that list it (none: just the one)
    candidateUnion(bakers, leaves, owners);
    // Exact check before allocating: density leaves plus vel leaves (at most as many, each 3x
    // larger, at 1/scale^3 of the count, doubled for the dilation).
    const double s3 = std::pow(double(o.velocityVoxelScale), 3);
    const double velLeaves = withVelocity ? 2.0 * double(leaves.size()) / s3 + 1 : 0;
    checkBudget(o, ctx, double(leaves.size()) * sizeof(FloatLeaf) + velLeaves * sizeof(VecLeaf),
                (std::to_string(leaves.size()) + " density leaf nodes").c_str());
    std::vector<FloatLeaf*> baked(leaves.size(), nullptr);
    tbb::parallel_for(size_t(0), leaves.size(), [&](size_t i) {
        // The sources add into a buffer of zeros on the stack, then the threshold; a node is
        // allocated only for a leaf with active voxels (many candidates hold none: the deck's
        // leaf columns reach from the lowest underside to the highest top).
        if (interrupted()) return;  // the rest is skipped; thrown once the tree owns what was made
        alignas(16) float values[kLeafVoxels] = {};
        addCandidate(bakers, leaves, owners, i, values);
        uint64_t words[kLeafVoxels / 64];
        uint64_t any = 0;
        const __m128 cut = _mm_set1_ps(cutoff);
        for (Index w = 0; w < Index(kLeafVoxels / 64); ++w) {
            uint64_t bits = 0;
            float* v = values + w * 64;
            for (int k = 0; k < 64; k += 4) {  // four voxels at a time: compare, mask bits, zero the rest
                const __m128 x = _mm_load_ps(v + k), keep = _mm_cmpge_ps(x, cut);
                bits |= uint64_t(unsigned(_mm_movemask_ps(keep))) << k;
                _mm_store_ps(v + k, _mm_and_ps(x, keep));  // below the cutoff: inactive, and the background
            }
            words[w] = bits;
            any |= bits;
        }
        if (!any) return;
        auto leaf = std::make_unique<FloatLeaf>(Coord(leaves[i].x, leaves[i].y, leaves[i].z), 0.f, false);
        std::memcpy(leaf->buffer().data(), values, sizeof values);
        FloatLeaf::NodeMaskType& on = leaf->getValueMask();
        for (Index w = 0; w < Index(kLeafVoxels / 64); ++w) on.getWord<uint64_t>(w) = words[w];
        baked[i] = leaf.release();
    });
    for (FloatLeaf* leaf : baked)
        if (leaf) tree.addLeaf(leaf);  // takes ownership
    throwIfInterrupted();
    return leaves.size();
}

/// The air debris moves through, beside the density: the funnel's core (r <= its radius, all
/// the way up) and the surface inflow layer around its foot (r <= 1.5 Rin, y <= 3 inflow depths),
/// where the corner flow lifts what lies on the ground. Calls mark(i, j, k) for each vel voxel.
template <class Mark>
void markDebrisAir(const FunnelShape& shape, const WindModel& wind, double step, Mark&& mark) {
    const double top = shape.topY(), layer = 3 * wind.inflowDepthFraction * top;
    for (int j = 0; j * step <= top; ++j) {
        const double y = j * step;
        const Vec3 c = shape.centreAt(y);
        const double core = shape.radiusAt(y);
        const double r = y <= layer ? std::max(core, 1.5 * wind.inflowRadii * wind.coreRadiusScale * core) : core;
        const int i0 = int(std::floor((c.x - r) / step)), i1 = int(std::ceil((c.x + r) / step));
        const int k0 = int(std::floor((c.z - r) / step)), k1 = int(std::ceil((c.z + r) / step));
        for (int k = k0; k <= k1; ++k)
            for (int i = i0; i <= i1; ++i) {
                const double dx = i * step - c.x, dz = k * step - c.z;
                if (dx * dx + dz * dz <= r * r) mark(i, j, k);
            }
    }
}

/// Cd of the volume layers (the deck) is baked at this many of their voxels.
constexpr int kLayerColourScale = 4;

/// Coarse voxels under active density, dilated by one voxel (vel and Cd are defined a little
/// beyond the density, so a sampler interpolating at its edge reads defined values).
openvdb::MaskTree coarseDensityMask(const openvdb::FloatGrid& density, int scale) {
    openvdb::MaskTree mask;
    {
        openvdb::tree::ValueAccessor<openvdb::MaskTree> acc(mask);
        for (auto it = density.tree().cbeginValueOn(); it; ++it) {
            const Coord c = it.getCoord();
            acc.setValueOn(Coord(floorDiv(c.x(), scale), floorDiv(c.y(), scale), floorDiv(c.z(), scale)));
        }
    }
    openvdb::tools::dilateActiveValues(mask, 1, openvdb::tools::NN_FACE_EDGE_VERTEX, openvdb::tools::IGNORE_TILES);
    return mask;
}

/// The vel topology: the coarse density mask plus the debris air (markDebrisAir); bakeVelLeaves
/// leaves none below the ground.
openvdb::Vec3STree::Ptr velTopology(const openvdb::FloatGrid& density, int scale, const FunnelShape& shape,
                                    const WindModel& wind, double step) {
    openvdb::MaskTree mask = coarseDensityMask(density, scale);
    {
        openvdb::tree::ValueAccessor<openvdb::MaskTree> acc(mask);
        markDebrisAir(shape, wind, step, [&](int i, int j, int k) { acc.setValueOn(Coord(i, j, k)); });
    }
    return std::make_shared<openvdb::Vec3STree>(mask, openvdb::Vec3s(0.f), openvdb::TopologyCopy());
}

/// Evaluates the wind at every active voxel of the vel tree (leaves in parallel).
void bakeVelLeaves(openvdb::Vec3STree& tree, const FunnelShape& shape, const WindField& wind, double step, UpAxis up) {
    std::vector<VecLeaf*> leaves;
    tree.getNodes(leaves);
    tbb::parallel_for(size_t(0), leaves.size(), [&](size_t i) {
        VecLeaf& leaf = *leaves[i];
        const Coord o = leaf.origin();
        Vec3 c[kLeafDim];
        double rf[kLeafDim];
        for (int y = 0; y < kLeafDim; ++y) {
            c[y] = shape.centreAt((o.y() + y) * step);
            rf[y] = shape.radiusAt((o.y() + y) * step);
        }
        for (auto it = leaf.beginValueOn(); it; ++it) {
            const Coord ijk = it.getCoord();
            if (ijk.y() < 0) {
                it.setValueOff();
                continue;
            }
            const Vec3 p{ijk.x() * step, ijk.y() * step, ijk.z() * step};
            const int row = ijk.y() - o.y();
            it.setValue(toFileAxes(wind.velocityAt(p, c[row], rf[row]), up));
        }
    });
}

/// Cd: the colour field at every voxel of the coarse topology over `density` (leaves in parallel).
openvdb::Vec3SGrid::Ptr bakeColour(const openvdb::FloatGrid& density, int scale, double voxel, UpAxis up,
                                   const ColourField& colour) {
    auto tree = std::make_shared<openvdb::Vec3STree>(coarseDensityMask(density, scale), openvdb::Vec3s(0.f),
                                                     openvdb::TopologyCopy());
    std::vector<VecLeaf*> leaves;
    tree->getNodes(leaves);
    const double step = voxel * scale;
    tbb::parallel_for(size_t(0), leaves.size(), [&](size_t i) {
        for (auto it = leaves[i]->beginValueOn(); it; ++it) {
            const Coord ijk = it.getCoord();
            const Vec3 c = colour.colour(Vec3{ijk.x() * step, ijk.y() * step, ijk.z() * step});
            it.setValue(openvdb::Vec3s(float(c.x), float(c.y), float(c.z)));
        }
    });
    openvdb::tools::pruneInactive(*tree);
    auto grid = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
    grid->setTransform(makeTransform(step, up));
    grid->setTree(tree);
    return grid;
}

}  // namespace

FrameEstimate sampleFrameEstimate(const CacheOptions& o, const FrameContext& ctx, size_t sampleLeaves) {
    FrameEstimate e = estimateFrame(o, ctx);
    if (ctx.empty || ctx.shape.sections().size() < 2 || sampleLeaves == 0) return e;
    initOpenVdb();
    const auto sources = makeFrameSources(frameSourceContext(o, ctx, true));
    std::vector<std::string> volumes{kFunnelVolume};
    for (const auto& source : sources)
        if (std::find(volumes.begin(), volumes.end(), source->volume()) == volumes.end())
            volumes.push_back(source->volume());
    const int scale = o.velocityVoxelScale;
    e.densityVoxels = e.velVoxels = e.extraVoxels = 0;
    for (const std::string& volume : volumes) {
        const bool main = volume == kFunnelVolume;
        std::vector<std::unique_ptr<SourceBaker>> bakers;
        const float cutoff = volumeCutoff(sources, volume, o);
        for (const auto& source : sources)
            if (source->volume() == volume) {
                const double voxel = source->voxelMeters(o.voxelSizeMeters);
                bakers.push_back(source->baker(voxel, o.bandVoxels * voxel));
            }
        std::vector<LeafOrigin> leaves;
        std::vector<std::vector<int>> owners;
        candidateUnion(bakers, leaves, owners);
        if (leaves.empty()) continue;
        // Every k-th candidate leaf, baked as the bake does: its active voxels, and the vel
        // voxels (scale^3 density voxels each) they fall in, scaled up to every candidate.
        const size_t step = std::max<size_t>(1, (leaves.size() + sampleLeaves - 1) / sampleLeaves);
        std::vector<size_t> picked;
        for (size_t i = step / 2; i < leaves.size(); i += step) picked.push_back(i);
        std::vector<double> active(picked.size(), 0), cells(picked.size(), 0);
        tbb::parallel_for(size_t(0), picked.size(), [&](size_t k) {
            alignas(16) float values[kLeafVoxels] = {};
            addCandidate(bakers, leaves, owners, picked[k], values);
            // The leaf's vel cells (coarseDensityMask: the cells of active voxels, dilated by
            // one) within its own box, so that neighbouring leaves count theirs.
            const LeafOrigin& l = leaves[picked[k]];
            const auto cell = [&](int v, int origin) { return floorDiv(v + origin, scale) - floorDiv(origin, scale); };
            const int m = cell(kLeafDim - 1, 0) + 2;  // cells a leaf can span
            const auto at = [m](int x, int y, int z) {
                return (size_t(x) * size_t(m) + size_t(y)) * size_t(m) + size_t(z);
            };
            std::vector<char> touched(size_t(m) * size_t(m) * size_t(m), 0);
            int hi[3] = {0, 0, 0};
            for (int x = 0; x < kLeafDim; ++x)
                for (int y = 0; y < kLeafDim; ++y)
                    for (int z = 0; z < kLeafDim; ++z) {
                        const int c[3] = {cell(x, l.x), cell(y, l.y), cell(z, l.z)};
                        for (int a = 0; a < 3; ++a) hi[a] = std::max(hi[a], c[a]);
                        if (!(values[leafOffset(x, y, z)] >= cutoff)) continue;
                        active[k] += 1;
                        touched[at(c[0], c[1], c[2])] = 1;
                    }
            for (int x = 0; x <= hi[0]; ++x)
                for (int y = 0; y <= hi[1]; ++y)
                    for (int z = 0; z <= hi[2]; ++z) {
                        bool near = false;
                        for (int dx = -1; dx <= 1 && !near; ++dx)
                            for (int dy = -1; dy <= 1 && !near; ++dy)
                                for (int dz = -1; dz <= 1 && !near; ++dz) {
                                    const int u = x + dx, v = y + dy, w = z + dz;
                                    near = u >= 0 && v >= 0 && w >= 0 && u <= hi[0] && v <= hi[1] && w <= hi[2] &&
                                           touched[at(u, v, w)];
                                }
                        cells[k] += near;
                    }
        });
        throwIfInterrupted();
        double a = 0, c = 0;
        for (size_t k = 0; k < picked.size(); ++k) {
            a += active[k];
            c += cells[k];
        }
        const double perLeaf = double(leaves.size()) / double(picked.size());
        if (main) {
            e.densityVoxels = a * perLeaf;
            size_t air = 0;  // the debris air (velTopology), counted whole: it is cheap to list
            markDebrisAir(ctx.shape, o.wind, o.voxelSizeMeters * scale, [&](int, int j, int) { air += j >= 0; });
            e.velVoxels = c * perLeaf + double(air);
        } else {
            e.extraVoxels += a * perLeaf;
        }
    }
    e.diskBytes = diskBytesOf(o, e);
    return e;
}

BakedFrame bakeFrame(const CacheOptions& o, const FrameContext& ctx, bool withVelocity) {
    initOpenVdb();
    const auto t0 = std::chrono::steady_clock::now();
    const double vs = o.voxelSizeMeters, vsVel = vs * o.velocityVoxelScale, band = o.bandVoxels * vs;
    BakedFrame out;
    BakedFrame::Impl& im = out.impl();
    im.density = openvdb::FloatGrid::create(0.f);
    im.density->setTransform(makeTransform(vs, o.up));
    im.vel = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
    im.vel->setTransform(makeTransform(vsVel, o.up));
    if (!ctx.empty && ctx.shape.sections().size() >= 2) {
        checkBudget(o, ctx, estimateFrameBytes(o, ctx), "estimated from the shell volume");
        const auto sources = makeFrameSources(frameSourceContext(o, ctx, true));
        im.frameBounds = frameBounds(sources);
        // Each volume bakes its own sources at its own voxel size: the main one (and its vel) here,
        // the others (the deck) at the same time in tasks of their own, so they fill the cores the
        // main volume's serial steps leave idle. Each grid is built by one task alone and the
        // extras are kept in the volumes' order: the grids do not depend on the thread count.
        std::vector<std::string> volumes{kFunnelVolume};
        for (const auto& source : sources)
            if (std::find(volumes.begin(), volumes.end(), source->volume()) == volumes.end())
                volumes.push_back(source->volume());
        // The colour fields first, in order: they may read the footage, which is not thread-safe.
        std::vector<std::unique_ptr<ColourField>> colours(volumes.size());
        if (o.colourOf)
            for (size_t v = 0; v < volumes.size(); ++v) colours[v] = o.colourOf(ctx, volumes[v]);
        im.extras.resize(volumes.size() - 1);
        const auto bakeVolume = [&](size_t v) {
            const std::string& volume = volumes[v];
            const bool main = v == 0;
            double voxel = vs;
            std::vector<std::unique_ptr<SourceBaker>> bakers;
            for (const auto& source : sources)
                if (source->volume() == volume) {
                    voxel = source->voxelMeters(vs);
                    bakers.push_back(source->baker(voxel, main ? band : o.bandVoxels * voxel));
                }
            openvdb::FloatGrid::Ptr grid = main ? im.density : openvdb::FloatGrid::create(0.f);
            grid->setTransform(makeTransform(voxel, o.up));
            const size_t leaves =
                bakeDensity(grid->tree(), bakers, o, ctx, main && withVelocity, volumeCutoff(sources, volume, o));
            openvdb::tools::pruneInactive(grid->tree());
            if (main) im.evaluated = leaves * FloatLeaf::SIZE;
            // Cd at the vel's coarser voxel for the funnel, at 4 deck voxels for the deck (its colour
            // varies over hundreds of metres; at its own voxel Cd would outweigh its density).
            openvdb::Vec3SGrid::Ptr cd =
                colours[v] ? bakeColour(*grid, main ? o.velocityVoxelScale : kLayerColourScale, voxel, o.up, *colours[v])
                           : nullptr;
            if (main) im.colour = cd;
            else im.extras[v - 1] = {volume, grid, cd};
        };
        tbb::task_group others;
        for (size_t v = 1; v < volumes.size(); ++v) others.run([&bakeVolume, v] { bakeVolume(v); });
        std::exception_ptr failed;
        try {
            bakeVolume(0);
            if (withVelocity) {
                const WindField wind(o.wind, ctx.shape);
                openvdb::Vec3STree::Ptr tree = velTopology(*im.density, o.velocityVoxelScale, ctx.shape, o.wind, vsVel);
                bakeVelLeaves(*tree, ctx.shape, wind, vsVel, o.up);
                openvdb::tools::pruneInactive(*tree);
                im.vel->setTree(tree);
            }
        } catch (...) {
            failed = std::current_exception();
        }
        others.wait();  // rethrows what a task threw
        if (failed) std::rethrow_exception(failed);
    }
    im.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
}

namespace {

/// Closes a written stream and throws OutputError naming `path` when any write failed.
void checkedClose(std::ofstream& os, const std::string& path) {
    os.close();
    if (os.fail())
        throw OutputError("writing " + path + " failed (disk full or file too large?): " + std::strerror(errno));
}

/// openvdb::io::File::write ignores the state of its stream, so a full disk or a file-size limit
/// left a short file that was then renamed into place as a finished frame. This writes the same
/// seekable archive (Archive::write, as File does) through a stream it checks.
class CheckedVdbWriter : public openvdb::io::Archive {
public:
    void writeFile(const std::string& tempPath, const std::string& path, const openvdb::GridCPtrVec& grids,
                   const openvdb::MetaMap& meta) const {
        std::ofstream os(tempPath, std::ios::binary | std::ios::trunc);
        if (!os) throw OutputError("cannot write " + path + ": " + std::strerror(errno));
        Archive::write(os, grids, /*seekable=*/true, meta);
        checkedClose(os, path);
    }
};

nlohmann::json paramsJson(const FunnelParams& p) {
    return {{"x", p.x}, {"y", p.y}, {"height", p.height}, {"left", p.left}, {"right", p.right}};
}

/// The layers in the scene's spelling (densityLayerTable's keys).
nlohmann::json layersJson(const DensityParams& d) {
    nlohmann::json a = nlohmann::json::array();
    for (const DensityLayer& l : d.layers) a.push_back(densityLayerTable().toJson(l));
    return a;
}

/// File-level metadata: provenance, units and the generator's parameters (vdb_exr_conventions 2.4).
/// `creator` names tornadovdb (never "Houdini", which would make Blender rotate the import).
openvdb::MetaMap fileMetadata(const CacheOptions& o, const FrameContext& ctx, double densityScaleHint) {
    openvdb::MetaMap m;
    const std::string creator = std::string("tornadovdb ") + TORNADO_VERSION;
    m.insertMeta("creator", openvdb::StringMetadata(creator));
    m.insertMeta("tornadovdb_version", openvdb::StringMetadata(TORNADO_VERSION));
    m.insertMeta("frame", openvdb::Int32Metadata(ctx.frame));
    m.insertMeta("fps", openvdb::DoubleMetadata(ctx.fps));
    m.insertMeta("time_seconds", openvdb::DoubleMetadata(ctx.timeSeconds));
    m.insertMeta("units", openvdb::StringMetadata("meters"));
    m.insertMeta("velocity_units", openvdb::StringMetadata("m/s"));
    m.insertMeta("up_axis", openvdb::StringMetadata(upAxisNames()(o.up)));
    m.insertMeta("seed", openvdb::Int64Metadata(int64_t(o.density.seed)));
    m.insertMeta("source_clip", openvdb::StringMetadata(ctx.sourceClip));
    m.insertMeta("fit_file", openvdb::StringMetadata(ctx.fitPath));
    m.insertMeta("fit_params", openvdb::StringMetadata(paramsJson(ctx.params).dump()));
    m.insertMeta("fit_x", openvdb::DoubleMetadata(ctx.params.x));
    m.insertMeta("fit_y", openvdb::DoubleMetadata(ctx.params.y));
    m.insertMeta("fit_height", openvdb::DoubleMetadata(ctx.params.height));
    m.insertMeta("meters_per_pixel", openvdb::DoubleMetadata(ctx.metersPerPixel));
    m.insertMeta("voxel_size", openvdb::DoubleMetadata(o.voxelSizeMeters));
    m.insertMeta("vel_voxel_size", openvdb::DoubleMetadata(o.voxelSizeMeters * o.velocityVoxelScale));
    m.insertMeta("density_scale_hint", openvdb::DoubleMetadata(densityScaleHint));
    m.insertMeta("wind_model", openvdb::StringMetadata(vortexTypeNames()(o.wind.type)));
    m.insertMeta("peak_speed", openvdb::DoubleMetadata(o.wind.peakSpeed));
    m.insertMeta("swirl", openvdb::StringMetadata(swirlDirectionNames()(o.wind.direction)));
    m.insertMeta("fbm_octaves", openvdb::DoubleMetadata(o.density.fbm.octaves));
    m.insertMeta("fbm_lacunarity", openvdb::DoubleMetadata(o.density.fbm.lacunarity));
    m.insertMeta("fbm_gain", openvdb::DoubleMetadata(o.density.fbm.gain));
    m.insertMeta("density_layers", openvdb::StringMetadata(layersJson(o.density).dump()));
    m.insertMeta("empty_frame", openvdb::BoolMetadata(ctx.empty));
    return m;
}

uint32_t compressionFlags(Compression c) {
    switch (c) {
        case Compression::Blosc: return openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK;
        case Compression::Zip: return openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK;
        case Compression::None: return openvdb::io::COMPRESS_NONE;
    }
    return openvdb::io::COMPRESS_NONE;
}

/// One volume's file compression. The funnel's takes the cache's. The deck's (a volume of its own)
/// is half-float noise that Blosc barely shrinks, for more than twice the write's CPU (its
/// thousands of leaves compressed one by one; docs/benchmarks.md): under `blosc` it keeps the
/// active mask's compression alone (lossless; every OpenVDB reader reads either). Zip and none
/// stay as asked.
uint32_t volumeCompression(const CacheOptions& o, const std::string& volume) {
    if (volume != kFunnelVolume && o.compression == Compression::Blosc) return openvdb::io::COMPRESS_ACTIVE_MASK;
    return compressionFlags(o.compression);
}

/// Writes one volume's file: `density` (a fog volume), and `vel` and `Cd` when given, with the
/// frame's metadata (and, for the main volume, the sources' bounds an auto-framed camera frames).
void writeVdb(const std::string& path, const CacheOptions& o, const FrameContext& ctx, const std::string& volume,
              const openvdb::FloatGrid::Ptr& density, const openvdb::Vec3SGrid::Ptr& vel,
              const openvdb::Vec3SGrid::Ptr& colour, double hint, const BBox3& frameBounds) {
    const std::string creator = std::string("tornadovdb ") + TORNADO_VERSION;
    density->setName("density");
    density->setGridClass(openvdb::GRID_FOG_VOLUME);
    density->setCreator(creator);
    density->setSaveFloatAsHalf(o.precision == Precision::Half);
    density->insertMeta("density_scale_hint", openvdb::DoubleMetadata(hint));
    openvdb::GridCPtrVec grids{density};
    if (vel) {
        vel->setName("vel");
        vel->setGridClass(openvdb::GRID_UNKNOWN);
        vel->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
        vel->setCreator(creator);
        vel->setSaveFloatAsHalf(o.precision == Precision::Half);
        vel->insertMeta("velocity_units", openvdb::StringMetadata("m/s"));
        grids.push_back(vel);
    }
    if (colour) {
        // Houdini's colour attribute; Blender's Principled Volume reads it as its Color Attribute.
        colour->setName("Cd");
        colour->setGridClass(openvdb::GRID_UNKNOWN);
        colour->setVectorType(openvdb::VEC_INVARIANT);
        colour->setCreator(creator);
        colour->setSaveFloatAsHalf(o.precision == Precision::Half);
        colour->insertMeta("color_space", openvdb::StringMetadata("linear sRGB"));
        // A layer shaded by the plate (the deck): its Cd is the radiance the matched camera saw
        // there, not a tint of the light it scatters (the render, Blender's import read this).
        const VolumeLayer* layer = findVolumeLayer(volume);
        if (o.plateRadiance && layer && layer->plateRadiance())
            colour->insertMeta(kColourRoleMeta, openvdb::StringMetadata(kColourRoleRadiance));
        grids.push_back(colour);
    }
    AtomicFile file(path);
    try {
        CheckedVdbWriter vdb;
        vdb.setCompression(volumeCompression(o, volume));
        openvdb::MetaMap meta = fileMetadata(o, ctx, hint);
        meta.insertMeta("volume", openvdb::StringMetadata(volume));
        if (const VolumeLayer* layer = findVolumeLayer(volume))  // how the render's plate match lights it
            meta.insertMeta("plate_gain", openvdb::StringMetadata(plateGainName(layer->plateGain())));
        if (!frameBounds.empty()) {
            // What an auto-framed camera frames (the preview frames the same box): the sources'
            // bounds, in the file's axes.
            const openvdb::Vec3s lo = toFileAxes(frameBounds.min, o.up), hi = toFileAxes(frameBounds.max, o.up);
            meta.insertMeta("frame_bounds_min", openvdb::Vec3DMetadata(openvdb::Vec3d(std::min(lo.x(), hi.x()),
                                                                                    std::min(lo.y(), hi.y()),
                                                                                    std::min(lo.z(), hi.z()))));
            meta.insertMeta("frame_bounds_max", openvdb::Vec3DMetadata(openvdb::Vec3d(std::max(lo.x(), hi.x()),
                                                                                    std::max(lo.y(), hi.y()),
                                                                                    std::max(lo.z(), hi.z()))));
        }
        vdb.writeFile(file.tempPath(), path, grids, meta);
    } catch (const openvdb::Exception& e) {
        throw OutputError("cannot write " + path + ": " + e.what());
    }
    file.commit();
}

/// One volume's .nvdb: its density and, when given, vel and Cd (the grids of its .vdb). A NanoVDB
/// file holds no file metadata: a Z-up file says so in its grids' maps (makeTransform's turn
/// about X), which the renderer reads as the up axis.
void writeNanoVdb(const std::string& path, const openvdb::FloatGrid::Ptr& density, const openvdb::Vec3SGrid::Ptr& vel,
                  const openvdb::Vec3SGrid::Ptr& colour) {
    AtomicFile file(path);
    std::ofstream os;
    try {
        std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> handles;
        handles.push_back(nanovdb::openToNanoVDB(*density));
        if (vel) handles.push_back(nanovdb::openToNanoVDB(*vel));
        if (colour) handles.push_back(nanovdb::openToNanoVDB(*colour));
        // Our own stream, checked (nanovdb::io::writeGrids(fileName) is not): see CheckedVdbWriter.
        os.open(file.tempPath(), std::ios::binary | std::ios::trunc);
        if (!os) throw OutputError("cannot write " + path + ": " + std::strerror(errno));
        nanovdb::io::writeGrids(os, handles);
    } catch (const OutputError&) {
        throw;
    } catch (const std::exception& e) {
        throw OutputError("cannot write " + path + ": " + e.what());
    }
    checkedClose(os, path);
    file.commit();
}

}  // namespace

CacheFrameStats writeFrameFiles(const CacheOptions& o, const FrameContext& ctx, const BakedFrame& baked) {
    const auto t0 = std::chrono::steady_clock::now();
    CacheFrameStats st;
    st.frame = ctx.frame;
    st.path = framePath(o.outDir, o.prefix, ctx.frame, "vdb");
    st.densityVoxels = baked.densityActiveVoxels();
    st.velVoxels = baked.velActiveVoxels();
    st.bakeSeconds = baked.impl().seconds;
    double hint = 1;
    if (!ctx.empty) hint = FunnelDensity(o.density, o.wind, ctx.shape, ctx.timeSeconds, o.voxelSizeMeters, false).densityScaleHint();
    const BakedFrame::Impl& im = baked.impl();
    // The other volumes' files (the deck's) are written while the main one is: compressing and
    // writing a file is serial, so two files at once keep both cores busy. Each file is written by
    // one task alone, its bytes as they were.
    st.extraFiles.resize(im.extras.size());
    tbb::task_group others;
    for (size_t i = 0; i < im.extras.size(); ++i)
        others.run([&, i] {
            const BakedFrame::Impl::Extra& e = im.extras[i];
            const std::string path = framePath(o.outDir, e.name, ctx.frame, "vdb");
            writeVdb(path, o, ctx, e.name, e.density, nullptr, e.colour, 1, BBox3{});
            std::error_code ec;
            st.extraFiles[i] = {path, std::filesystem::file_size(path, ec), e.density->activeVoxelCount(), e.name};
            if (o.nanovdb) writeNanoVdb(framePath(o.outDir, e.name, ctx.frame, "nvdb"), e.density, nullptr, e.colour);
        });
    std::exception_ptr failed;
    bool mainWritten = false;
    try {
        writeVdb(st.path, o, ctx, kFunnelVolume, im.density, im.vel, im.colour, hint, im.frameBounds);
        mainWritten = true;
        if (o.nanovdb) writeNanoVdb(framePath(o.outDir, o.prefix, ctx.frame, "nvdb"), im.density, im.vel, im.colour);
    } catch (...) {
        failed = std::current_exception();
    }
    try {
        others.wait();  // rethrows what a task threw
    } catch (...) {
        if (!failed) failed = std::current_exception();
    }
    if (failed) {
        // A frame is written whole or not at all: the files this call finished for its other
        // volumes go with the one that failed (files of an earlier run it did not replace stay).
        std::error_code ec;
        for (const CacheFrameStats::ExtraFile& e : st.extraFiles)
            if (!e.path.empty()) {
                std::filesystem::remove(e.path, ec);
                if (o.nanovdb) std::filesystem::remove(framePath(o.outDir, e.volume, ctx.frame, "nvdb"), ec);
            }
        if (mainWritten) std::filesystem::remove(st.path, ec);
        std::rethrow_exception(failed);
    }
    std::error_code ec;
    st.fileBytes = std::filesystem::file_size(st.path, ec);
    st.writeSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return st;
}

std::vector<CacheFrameStats> writeCache(const CacheOptions& o) {
    o.check();
    const FitSequence seq = readFitShot(o.fitPath, o.shape.shot);
    if (seq.frames.empty()) throw InputError(o.fitPath + ": found no frames, expected at least one fitted frame");
    const int first = seq.frames.front().frame, last = seq.frames.back().frame;
    const std::vector<int> frames = parseFrameSpec(o.frames, last, o.fitPath, first);
    std::vector<const FitFrame*> chosen;
    for (int f : frames) {
        auto it = std::find_if(seq.frames.begin(), seq.frames.end(), [f](const FitFrame& x) { return x.frame == f; });
        if (it == seq.frames.end())
            throw InputError(o.fitPath + ": frame " + std::to_string(f) + " was not fitted (the fit holds frames " +
                             std::to_string(first) + "-" + std::to_string(last) + " with gaps)");
        chosen.push_back(&*it);
    }
    // Refuse before anything is allocated or written: every selected frame against the budget.
    for (const FitFrame* f : chosen) {
        const FrameContext ctx = makeFrameContext(o, seq, *f);
        if (!ctx.empty) checkBudget(o, ctx, estimateFrameBytes(o, ctx), "estimated from the shell volume");
    }
    ensureOutputDir(o.outDir);
    std::vector<CacheFrameStats> stats;
    Progress progress("cache", chosen.size());
    for (const FitFrame* f : chosen) {
        throwIfInterrupted();
        // Bake, write, free: one frame's grids in memory at a time.
        const FrameContext ctx = makeFrameContext(o, seq, *f);
        CacheFrameStats st;
        {
            const BakedFrame baked = bakeFrame(o, ctx);
            st = writeFrameFiles(o, ctx, baked);
        }
        char note[256];
        uintmax_t bytes = st.fileBytes;
        std::string extra;
        for (const CacheFrameStats::ExtraFile& e : st.extraFiles) {
            bytes += e.bytes;
            extra += " + " + std::to_string(e.voxels) + " " + std::filesystem::path(e.path).stem().stem().string();
        }
        std::snprintf(note, sizeof note, "frame %d: %zu density + %zu vel%s voxels, %.1f MB, bake %.2f s, write %.2f s",
                      st.frame, st.densityVoxels, st.velVoxels, extra.c_str(), double(bytes) / 1e6, st.bakeSeconds,
                      st.writeSeconds);
        progress.done(note);
        stats.push_back(st);
    }
    progress.finish();
    if (o.mesh) {
        // The shape module's exports: funnel.####.obj per frame + control_points.json (Y up, as
        // OBJ importers expect; Blender's converts to Z up itself).
        ShapeExportOptions ex;
        ex.source = o.fitPath;
        writeShapeExports(o.outDir, seq, o.shape, frames, ex);
    }
    return stats;
}

}  // namespace tornado
