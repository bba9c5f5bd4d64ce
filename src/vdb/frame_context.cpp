// Frame contexts and the analytic memory estimate: no OpenVDB here (the tree nodes' sizes come
// from treeNodeBytes, in vdb_cache.cpp).
#include <algorithm>
#include <cmath>

#include "tornado/core/error.h"
#include "tornado/fields/density_source.h"
#include "tornado/shape/shape_export.h"
#include "tornado/vdb/vdb_cache.h"

namespace tornado {

double sequenceMetersPerPixel(const CacheOptions& o, const FitSequence& seq) {
    return metersPerPixelFor(seq, o.shape);  // the shape module's scale rule, one per clip
}

FrameContext makeFrameContext(const CacheOptions& o, const FitSequence& seq, const FitFrame& f) {
    FrameContext ctx;
    ctx.frame = f.frame;
    ctx.fps = seq.fps;
    ctx.timeSeconds = seq.fps > 0 ? f.frame / seq.fps : 0;
    ctx.metersPerPixel = sequenceMetersPerPixel(o, seq);
    ctx.params = f.params;
    ctx.sourceClip = seq.sourceClip;
    ctx.fitPath = o.fitPath;
    ctx.empty = f.noFunnel && !f.held;
    ctx.inCloudFraction = inCloudFractionOf(o.inCloudFraction, f.frame);
    if (!ctx.empty) {
        const ShapeOptions so = resolvedShapeOptions(seq, o.shape);
        ctx.shape = FunnelShape::fromFit(f.params, so, ctx.metersPerPixel, f.frame);
        // Keyframed path and spine controls move the funnel itself, so density and wind follow.
        if (!o.motion.empty()) ctx.shape = applyMotion(ctx.shape, o.motion, f.frame);
    }
    return ctx;
}

SourceContext frameSourceContext(const CacheOptions& o, const FrameContext& ctx, bool tabulate) {
    SourceContext c;
    c.density = &o.density;
    c.layers = &o.layers;
    c.wind = &o.wind;
    c.shape = &ctx.shape;
    c.timeSeconds = ctx.timeSeconds;
    c.voxelMeters = o.voxelSizeMeters;
    c.tabulate = tabulate;
    c.eval = o.densityEval;
    c.inCloudFraction = ctx.inCloudFraction;
    return c;
}

FrameEstimate estimateFrame(const CacheOptions& o, const FrameContext& ctx) {
    FrameEstimate e;
    if (ctx.empty) return e;
    const double vs = o.voxelSizeMeters, vsVel = vs * o.velocityVoxelScale, band = o.bandVoxels * vs;
    // The density grid: every source's estimate at the density voxel; the vel grid (12 bytes a
    // voxel where the density's 4) over the same support at its coarser voxel, one voxel wider.
    // Each grid's tree nodes over its sources' box (padded as the bake pads): with a thin shell
    // band a 100 m funnel's nodes were 4/5 of its grids, which its voxels alone missed 4.5x.
    double bytes = 0;
    BBox3 main;
    for (const auto& s : makeFrameSources(frameSourceContext(o, ctx, false))) {
        if (s->volume() != "tornado") {  // a volume of its own: its density (and Cd) grid
            const double v = s->voxelMeters(vs);
            // Cd at 4 of its voxels: 12 bytes a voxel over 1/64 of them, one voxel wider.
            const double grid = s->estimateGridBytes(v, o.bandVoxels * v);
            bytes += grid * (o.colourOf ? 1.1 : 1.0);
            e.extraVoxels += grid / 4;
            BBox3 box = s->bounds();
            box.pad(o.bandVoxels * v);
            bytes += treeNodeBytes(box, v, false);
            if (o.colourOf) bytes += treeNodeBytes(box, 4 * v, true);
            continue;
        }
        const double density = s->estimateGridBytes(vs, band), vel = s->estimateGridBytes(vsVel, band + vsVel);
        bytes += density + 3.0 * vel * (o.colourOf ? 2.0 : 1.0);
        e.densityVoxels += density / 4;
        e.velVoxels += vel / 4;
        main.expand(s->bounds());
    }
    if (!main.empty()) {
        main.pad(band);
        main.pad(vsVel);
        main.min.y = std::max(main.min.y, 0.0);  // nothing is kept below the ground (index y < 0)
        bytes += treeNodeBytes(main, vs, false);
        bytes += treeNodeBytes(main, vsVel, true) * (o.colourOf ? 2.0 : 1.0);  // vel, and Cd at its voxel
    }
    e.memoryBytes = bytes;
    e.diskBytes = diskBytesOf(o, e);
    return e;
}

double diskBytesOf(const CacheOptions& o, const FrameEstimate& e) {
    // On disk a voxel is its values at the file's precision and a bit of its leaf's masks (the
    // tree's tables are not written). Blosc and Zip gain little on the density's noise, but vel
    // and Cd vary smoothly from voxel to voxel and shrink to about 2/5. Cd: the funnel's at its
    // vel voxels, the deck's at 4 of its voxels (1/64 of them).
    const double value = o.precision == Precision::Half ? 2 : 4, mask = 0.25;
    const double smooth = o.compression == Compression::None ? 1.0 : 0.4;
    const double vectors = e.velVoxels * (o.colourOf ? 2 : 1) + (o.colourOf ? e.extraVoxels / 64 : 0);
    double bytes = (e.densityVoxels + e.extraVoxels) * (value + mask) + vectors * (3 * value * smooth + mask);
    if (o.nanovdb)  // full floats, the funnel's density and vel
        bytes += e.densityVoxels * (4 + mask) + e.velVoxels * (12 + mask);
    return bytes;
}

double estimateFrameBytes(const CacheOptions& o, const FrameContext& ctx) { return estimateFrame(o, ctx).memoryBytes; }

}  // namespace tornado
