// The funnel as a density source to bake: candidate leaves from the shell band per voxel row,
// leaves filled by FunnelDensity::densityRun, and the memory estimate from the band's annulus.
// No OpenVDB: leaves are arrays.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "tornado/fields/funnel_density.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

namespace {

constexpr double kPi = 3.14159265358979323846;

int floorDiv(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

/// int(std::floor(v)) without a libm call (baseline x86-64 has no SSE4.1 roundsd); |v| < 2^31.
inline int floorInt(double v) {
    const int i = int(v);
    return v < double(i) ? i - 1 : i;
}

/// A voxel row's spine centre, radius and padded band.
struct Row {
    Vec3 c;
    double rf = 0;
    RadialBand band;
};

/// Leaf origins (index space, voxel centre i*step) whose voxel-centre box meets the padded band
/// annulus of one of its rows. Slabs are processed in parallel and joined in order, so the list
/// (and hence the tree) does not depend on the thread count.
std::vector<LeafOrigin> funnelLeaves(const FunnelDensity& field, const FunnelShape& shape, double step, double pad) {
    const int rows = int(std::ceil(field.top() / step));
    const int slabs = (rows + kLeafDim - 1) / kLeafDim;
    std::vector<std::vector<LeafOrigin>> perSlab(size_t(std::max(slabs, 0)));
    tbb::parallel_for(0, slabs, [&](int s) {
        Row r[kLeafDim];
        double x0 = 1e300, x1 = -1e300, z0 = 1e300, z1 = -1e300;
        for (int k = 0; k < kLeafDim; ++k) {
            const int j = s * kLeafDim + k;
            if (j >= rows) continue;
            const double y = j * step;
            r[k].c = shape.centreAt(y);
            r[k].rf = shape.radiusAt(y);
            r[k].band = field.band(y, r[k].rf);
            if (r[k].band.empty()) continue;
            r[k].band.rMin = std::max(0.0, r[k].band.rMin - pad);
            r[k].band.rMax += pad;
            x0 = std::min(x0, r[k].c.x - r[k].band.rMax);
            x1 = std::max(x1, r[k].c.x + r[k].band.rMax);
            z0 = std::min(z0, r[k].c.z - r[k].band.rMax);
            z1 = std::max(z1, r[k].c.z + r[k].band.rMax);
        }
        if (x0 > x1) return;
        const int lx0 = floorDiv(int(std::ceil(x0 / step)), kLeafDim),
                  lx1 = floorDiv(int(std::floor(x1 / step)), kLeafDim);
        const int lz0 = floorDiv(int(std::ceil(z0 / step)), kLeafDim),
                  lz1 = floorDiv(int(std::floor(z1 / step)), kLeafDim);
        for (int lx = lx0; lx <= lx1; ++lx)
            for (int lz = lz0; lz <= lz1; ++lz) {
                const double bx0 = lx * kLeafDim * step, bx1 = bx0 + (kLeafDim - 1) * step;
                const double bz0 = lz * kLeafDim * step, bz1 = bz0 + (kLeafDim - 1) * step;
                for (const Row& row : r) {
                    if (row.band.empty()) continue;
                    const double nx = std::max({bx0 - row.c.x, 0.0, row.c.x - bx1});
                    const double nz = std::max({bz0 - row.c.z, 0.0, row.c.z - bz1});
                    const double fx = std::max(std::abs(bx0 - row.c.x), std::abs(bx1 - row.c.x));
                    const double fz = std::max(std::abs(bz0 - row.c.z), std::abs(bz1 - row.c.z));
                    if (std::hypot(nx, nz) <= row.band.rMax && std::hypot(fx, fz) >= row.band.rMin) {
                        perSlab[size_t(s)].push_back(LeafOrigin{lx * kLeafDim, s * kLeafDim, lz * kLeafDim});
                        break;
                    }
                }
            }
    });
    std::vector<LeafOrigin> out;
    for (auto& v : perSlab) out.insert(out.end(), v.begin(), v.end());
    return out;
}

/// DensityEval::Baseline, one column (x, y, 0..7) of the leaf at o: the z runs whose voxel
/// centres can lie in the annulus rMin <= r <= rMax around row.c are evaluated and added.
void addColumnBaseline(float* values, const LeafOrigin& o, int x, int y, const DensityRow& row,
                       const FunnelDensity& field, double vs, double rMin, double rMax) {
    const double dx = (o.x + x) * vs - row.c.x;
    if (std::abs(dx) > rMax) return;
    const double zo = std::sqrt(rMax * rMax - dx * dx);
    const double zi = rMin > std::abs(dx) ? std::sqrt(rMin * rMin - dx * dx) : 0;
    const double runs[2][2] = {{row.c.z - zo, row.c.z - zi}, {row.c.z + zi, row.c.z + zo}};
    int zNext = 0;
    for (const auto& run : runs) {
        const int z0 = std::max(zNext, floorInt(run[0] / vs) - o.z);
        const int z1 = std::min(kLeafDim - 1, -floorInt(-(run[1] / vs)) - o.z);
        float d[kLeafDim];
        field.densityRun(row, (o.x + x) * vs, o.z + z0, z1 - z0 + 1, vs, d);
        for (int z = z0; z <= z1; ++z) values[leafOffset(x, y, z)] += d[z - z0];
        zNext = std::max(zNext, z1 + 1);
    }
}

class FunnelBaker : public SourceBaker {
public:
    FunnelBaker(const FunnelDensity& field, double vs, double pad) : field_(field), vs_(vs), pad_(pad) {
        if (field.eval() == DensityEval::Baseline) return;
        // The density rows of heights j * vs, once per frame (candidate leaves start at y = 0).
        int n = 0;
        leaves_ = funnelLeaves(field_, field_.shape(), vs_, pad_);
        for (const LeafOrigin& c : leaves_) n = std::max(n, c.y + kLeafDim);
        rows_.resize(size_t(n));
        const FunnelShape& shape = field.shape();
        tbb::parallel_for(0, n, [&](int j) {
            const double y = j * vs;
            rows_[size_t(j)] = field.row(y, shape.centreAt(y), shape.radiusAt(y));
        });
    }

    std::vector<LeafOrigin> candidateLeaves() const override {
        return field_.eval() == DensityEval::Baseline ? funnelLeaves(field_, field_.shape(), vs_, pad_) : leaves_;
    }

    void addLeaf(const LeafOrigin& o, float* values) const override {
        if (field_.eval() == DensityEval::Baseline) addLeafBaseline(o, values);
        else addLeafCulled(o, values);
    }

private:
    /// The reference evaluation: rows computed per leaf, z runs from the row-wide band (one voxel
    /// of slack; densityAt still rejects exactly, so the result does not depend on it).
    void addLeafBaseline(const LeafOrigin& o, float* values) const {
        const FunnelShape& shape = field_.shape();
        DensityRow rows[kLeafDim];
        for (int y = 0; y < kLeafDim; ++y) {  // spline lookups and shell constants once per row
            const double yy = (o.y + y) * vs_;
            rows[y] = field_.row(yy, shape.centreAt(yy), shape.radiusAt(yy));
        }
        for (int x = 0; x < kLeafDim; ++x)
            for (int y = 0; y < kLeafDim; ++y) {
                const DensityRow& row = rows[y];
                if (row.n == 0) continue;
                addColumnBaseline(values, o, x, y, row, field_, vs_, row.band.rMin - vs_, row.band.rMax + vs_);
            }
    }

    /// Per voxel row, boxBand gives the radii (in all and per shell) outside which the density
    /// over the leaf's angles is exactly 0; each x column of the row is evaluated as one run (the
    /// annulus' hole is rejected per voxel).
    void addLeafCulled(const LeafOrigin& o, float* values) const {
        const double vs = vs_, slack = 1e-6 * vs;  // the run's floor/ceil already round outwards
        for (int y = 0; y < kLeafDim; ++y) {
            const int j = o.y + y;
            if (j < 0 || j >= int(rows_.size())) continue;
            const DensityRow& row = rows_[size_t(j)];
            if (row.n == 0) continue;
            RadialBand shells[DensityRow::kMaxShells];
            const RadialBand b = field_.boxBand(row, o.x * vs - row.c.x, (o.x + kLeafDim - 1) * vs - row.c.x,
                                                o.z * vs - row.c.z, (o.z + kLeafDim - 1) * vs - row.c.z, shells);
            if (b.empty()) continue;
            const double rMax = b.rMax + slack;
            for (int x = 0; x < kLeafDim; ++x) {
                const double dx = (o.x + x) * vs - row.c.x;
                if (std::abs(dx) > rMax) continue;
                const double zo = std::sqrt(rMax * rMax - dx * dx);
                const int z0 = std::max(0, floorInt((row.c.z - zo) / vs) - o.z);
                const int z1 = std::min(kLeafDim - 1, -floorInt(-((row.c.z + zo) / vs)) - o.z);
                if (z1 < z0) continue;
                float d[kLeafDim];
                field_.densityRun(row, (o.x + x) * vs, o.z + z0, z1 - z0 + 1, vs, d, shells);
                float* column = values + leafOffset(x, y, 0);
                for (int z = z0; z <= z1; ++z) column[z] += d[z - z0];
            }
        }
    }

    const FunnelDensity& field_;
    double vs_, pad_;
    std::vector<LeafOrigin> leaves_;  // Culled: found with the rows
    std::vector<DensityRow> rows_;
};

}  // namespace

std::unique_ptr<SourceBaker> FunnelDensity::baker(double voxelMeters, double padMeters) const {
    return std::make_unique<FunnelBaker>(*this, voxelMeters, padMeters);
}

double FunnelDensity::estimateGridBytes(double step, double pad) const {
    const FunnelShape& shape = shape_;
    if (shape.sections().size() < 2) return 0;
    const double H = top_;
    // Annulus area of the band per voxel row, summed over rows; partially filled 8^3 leaves waste
    // about 60 % more (measured on default funnels), hence the factor.
    constexpr double kLeafWaste = 1.6;
    double n = 0;
    const double rows = std::ceil(H / step);
    const double stride = std::max(1.0, rows / 4096);  // sample very tall grids
    for (double j = 0; j < rows; j += stride) {
        const double y = j * step;
        // The detail reaches its clamp in few places: a fifth of its reach is what its voxels fill.
        const RadialBand b = band(y, shape.radiusAt(y), 0.2);
        if (b.empty()) continue;
        const double r0 = std::max(0.0, b.rMin - pad), r1 = b.rMax + pad;
        n += stride * kPi * (r1 * r1 - r0 * r0) / (step * step);
    }
    return kLeafWaste * n * 4.0;
}

float FunnelDensity::maxDensity(const BBox3& box) const {
    const BBox3 b = bounds();
    if (b.empty() || box.empty() || box.max.x < b.min.x || box.min.x > b.max.x || box.max.y < b.min.y ||
        box.min.y > b.max.y || box.max.z < b.min.z || box.min.z > b.max.z)
        return 0;
    // Each shell's shaped profile is at most 1: the sum of their peak densities bounds the sum.
    double sum = 0;
    // (The 3-D detail scales a layer's density by at most 1 + densityVariation.)
    const double detail = hasDetail() ? 1 + params_.detail.densityVariation : 1;
    for (const DensityLayer& l : params_.layers) sum += l.density * detail;
    if (params_.skirt.enabled) sum += params_.skirt.density;
    return float(sum);
}

}  // namespace tornado
