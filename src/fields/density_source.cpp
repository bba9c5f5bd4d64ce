// The registration list of a frame's density sources, and the generic bake of a source.
#include "tornado/fields/density_source.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "tornado/fields/funnel_density.h"
#include "tornado/fields/volume_layer.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

namespace {

int floorDiv8(double v) { return int(std::floor(v / kLeafDim)) * kLeafDim; }

}  // namespace

BoundsBaker::BoundsBaker(const DensitySource& source, double voxelMeters, double padMeters)
    : source_(source), vs_(voxelMeters), pad_(padMeters) {}

std::vector<LeafOrigin> BoundsBaker::candidateLeaves() const {
    std::vector<LeafOrigin> out;
    BBox3 b = source_.bounds();
    if (b.empty()) return out;
    b.pad(pad_);
    const int x0 = floorDiv8(std::ceil(b.min.x / vs_)), x1 = floorDiv8(std::floor(b.max.x / vs_));
    const int y0 = floorDiv8(std::ceil(b.min.y / vs_)), y1 = floorDiv8(std::floor(b.max.y / vs_));
    const int z0 = floorDiv8(std::ceil(b.min.z / vs_)), z1 = floorDiv8(std::floor(b.max.z / vs_));
    const int nx = (x1 - x0) / kLeafDim + 1;
    // Per slab of leaves in x, in parallel; joined in order.
    std::vector<std::vector<LeafOrigin>> slabs(size_t(std::max(nx, 0)));
    tbb::parallel_for(0, nx, [&](int i) {
        const int x = x0 + i * kLeafDim;
        for (int y = y0; y <= y1; y += kLeafDim)
            for (int z = z0; z <= z1; z += kLeafDim) {
                BBox3 leaf;  // the voxel centres' box, padded
                leaf.expand(Vec3{x * vs_, y * vs_, z * vs_});
                leaf.expand(Vec3{(x + kLeafDim - 1) * vs_, (y + kLeafDim - 1) * vs_, (z + kLeafDim - 1) * vs_});
                leaf.pad(pad_);
                if (source_.maxDensity(leaf) > 0) slabs[size_t(i)].push_back(LeafOrigin{x, y, z});
            }
    });
    for (auto& s : slabs) out.insert(out.end(), s.begin(), s.end());
    return out;
}

void BoundsBaker::addLeaf(const LeafOrigin& o, float* values) const {
    for (int x = 0; x < kLeafDim; ++x)
        for (int y = 0; y < kLeafDim; ++y)
            for (int z = 0; z < kLeafDim; ++z)
                values[leafOffset(x, y, z)] += source_.density(Vec3{(o.x + x) * vs_, (o.y + y) * vs_, (o.z + z) * vs_});
}

FunnelTop funnelTopOf(const FunnelShape& shape) {
    // The flare a funnel opens into under its cloud is often widest a little below its topmost
    // level, and that level can be a narrow sliver at one side (a fit's top row where the
    // silhouette's upper edge slants): anchored there the wall cloud hung beside the flare with
    // sky between them. So: the widest radius over the top fifth of the height, centred on the
    // radius²-weighted mean of the centres there (smooth from frame to frame).
    const double top = shape.topY(), bottom = shape.bottomY();
    const double from = top - 0.2 * (top - bottom);
    constexpr int kSamples = 16;
    FunnelTop t;
    double wx = 0, wz = 0, w = 0;
    for (int i = 0; i <= kSamples; ++i) {
        const double y = from + (top - from) * i / kSamples;
        const double r = shape.radiusAt(y);
        const Vec3 c = shape.centreAt(y);
        t.radius = std::max(t.radius, r);
        wx += r * r * c.x, wz += r * r * c.z, w += r * r;
    }
    t.centre = shape.centreAt(top);
    if (w > 0) t.centre.x = wx / w, t.centre.z = wz / w;
    t.centre.y = top;
    return t;
}

std::vector<std::unique_ptr<DensitySource>> makeFrameSources(const SourceContext& c) {
    std::vector<std::unique_ptr<DensitySource>> sources;
    if (!c.shape || c.shape->sections().size() < 2) return sources;
    // The funnel: its shells and the dust skirt at the ground.
    if (c.density && c.wind)
        sources.push_back(std::make_unique<FunnelDensity>(*c.density, *c.wind, *c.shape, c.timeSeconds, c.voxelMeters,
                                                          c.tabulate, c.eval, c.inCloudFraction > 0));
    for (const VolumeLayer* layer : volumeLayers())
        if (auto s = makeLayerSource(*layer, c)) sources.push_back(std::move(s));
    return sources;
}

std::unique_ptr<DensitySource> makeLayerSource(const VolumeLayer& layer, const SourceContext& c) {
    if (!c.shape || c.shape->sections().size() < 2 || !c.layers || !layer.enabled(*c.layers)) return nullptr;
    auto s = layer.makeSource(c);
    if (s && s->volume() != layer.name())
        throw InternalError("volume layer '" + layer.name() + "' made a source of volume '" + s->volume() + "'");
    return s;
}

BBox3 frameBounds(const std::vector<std::unique_ptr<DensitySource>>& sources) {
    BBox3 box;
    for (const auto& s : sources)
        if (s->volume() == kFunnelVolume) box.expand(s->bounds());
    return box;
}

}  // namespace tornado
