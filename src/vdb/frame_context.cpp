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
    c.deck = &o.deck;
    c.wind = &o.wind;
    c.shape = &ctx.shape;
    c.timeSeconds = ctx.timeSeconds;
    c.voxelMeters = o.voxelSizeMeters;
    c.tabulate = tabulate;
    c.eval = o.densityEval;
    c.inCloudFraction = ctx.inCloudFraction;
    return c;
}

double estimateFrameBytes(const CacheOptions& o, const FrameContext& ctx) {
    if (ctx.empty) return 0;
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
            bytes += s->estimateGridBytes(v, o.bandVoxels * v) * (o.colourOf ? 1.1 : 1.0);
            BBox3 box = s->bounds();
            box.pad(o.bandVoxels * v);
            bytes += treeNodeBytes(box, v, false);
            if (o.colourOf) bytes += treeNodeBytes(box, 4 * v, true);
            continue;
        }
        bytes += s->estimateGridBytes(vs, band) + 3.0 * s->estimateGridBytes(vsVel, band + vsVel) *
                                                      (o.colourOf ? 2.0 : 1.0);
        main.expand(s->bounds());
    }
    if (!main.empty()) {
        main.pad(band);
        main.pad(vsVel);
        main.min.y = std::max(main.min.y, 0.0);  // nothing is kept below the ground (index y < 0)
        bytes += treeNodeBytes(main, vs, false);
        bytes += treeNodeBytes(main, vsVel, true) * (o.colourOf ? 2.0 : 1.0);  // vel, and Cd at its voxel
    }
    return bytes;
}

}  // namespace tornado
