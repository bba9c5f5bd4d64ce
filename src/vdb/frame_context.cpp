// Frame contexts and the analytic memory estimate: no OpenVDB here.
#include <algorithm>
#include <cmath>

#include "tornado/core/error.h"
#include "tornado/fields/funnel_density.h"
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
    if (!ctx.empty) {
        const ShapeOptions so = resolvedShapeOptions(seq, o.shape);
        ctx.shape = FunnelShape::fromFit(f.params, so, ctx.metersPerPixel, f.frame);
        // Keyframed path and spine controls move the funnel itself, so density and wind follow.
        if (!o.motion.empty()) ctx.shape = applyMotion(ctx.shape, o.motion, f.frame);
    }
    return ctx;
}

double estimateFrameBytes(const CacheOptions& o, const FunnelShape& shape) {
    if (shape.sections().size() < 2) return 0;
    const double vs = o.voxelSizeMeters, vsVel = vs * o.velocityVoxelScale, H = shape.topY();
    const FunnelDensity field(o.density, o.wind, shape, 0, vs, false);
    // Annulus area of the band per voxel row, summed over rows; partially filled 8^3 leaves waste
    // about 60 % more (measured on default funnels), hence the factor.
    constexpr double kLeafWaste = 1.6, kPi = 3.14159265358979323846;
    auto voxels = [&](double step, double pad) {
        double n = 0;
        const double rows = std::ceil(H / step);
        const double stride = std::max(1.0, rows / 4096);  // sample very tall grids
        for (double j = 0; j < rows; j += stride) {
            const double y = j * step;
            const RadialBand b = field.band(y, shape.radiusAt(y));
            if (b.empty()) continue;
            const double r0 = std::max(0.0, b.rMin - pad), r1 = b.rMax + pad;
            n += stride * kPi * (r1 * r1 - r0 * r0) / (step * step);
        }
        return n;
    };
    const double band = o.bandVoxels * vs;
    return kLeafWaste * (voxels(vs, band) * 4.0 + voxels(vsVel, band + vsVel) * 12.0);
}

}  // namespace tornado
