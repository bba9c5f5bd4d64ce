// A volume layer that exists only in the tests: a low haze around the funnel's foot. It is the
// whole of what adding a layer takes (docs/architecture.md, "Adding a volume layer"): its
// settings and their table, its density, and one registration. Nothing else in the tree names it.
#include <algorithm>
#include <cmath>

#include "tornado/fields/volume_layer.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {
namespace {

struct HazeParams {
    bool enabled = true;
    double radiusMeters = 120;  // around the funnel's foot
    double heightMeters = 40;   // above the foot
    double density = 0.05;
    double voxelSizeMeters = 4;
};

const OptionTable<HazeParams>& hazeTable() {
    static const OptionTable<HazeParams> t = [] {
        using H = HazeParams;
        OptionTable<H> t("haze");
        t.value("enabled", &H::enabled, "bake the haze around the funnel's foot (haze.####.vdb)");
        t.value("radius_m", &H::radiusMeters, "its radius around the foot (m)", {1, 1e4});
        t.value("height_m", &H::heightMeters, "its height above the foot (m)", {1, 1e4});
        t.value("density", &H::density, "its density", {0, 10}, "--haze-density");
        t.value("voxel_size_m", &H::voxelSizeMeters, "its voxel (m)", {0.5, 100});
        return t;
    }();
    return t;
}

/// A cylinder of uniform density standing on the foot.
class Haze final : public DensitySource {
public:
    Haze(const HazeParams& p, const Vec3& foot) : p_(p), foot_(foot) {
        box_.expand(foot - Vec3{p.radiusMeters, 0, p.radiusMeters});
        box_.expand(foot + Vec3{p.radiusMeters, p.heightMeters, p.radiusMeters});
    }
    std::string name() const override { return "haze"; }
    std::string volume() const override { return "haze"; }
    double voxelMeters(double) const override { return p_.voxelSizeMeters; }
    BBox3 bounds() const override { return box_; }
    float density(const Vec3& q) const override {
        const double dx = q.x - foot_.x, dz = q.z - foot_.z;
        const bool in = dx * dx + dz * dz <= p_.radiusMeters * p_.radiusMeters && q.y >= foot_.y &&
                        q.y <= foot_.y + p_.heightMeters;
        return in ? float(p_.density) : 0.f;
    }
    float maxDensity(const BBox3& b) const override {
        const bool overlaps = b.max.x >= box_.min.x && b.min.x <= box_.max.x && b.max.y >= box_.min.y &&
                              b.min.y <= box_.max.y && b.max.z >= box_.min.z && b.min.z <= box_.max.z;
        return overlaps ? float(p_.density) : 0.f;
    }
    double estimateGridBytes(double voxelMeters, double padMeters) const override {
        BBox3 b = box_;
        b.pad(padMeters);
        const Vec3 e = b.max - b.min;
        return 4.0 * e.x * e.y * e.z / (voxelMeters * voxelMeters * voxelMeters);
    }
    std::unique_ptr<SourceBaker> baker(double voxelMeters, double padMeters) const override {
        return std::make_unique<BoundsBaker>(*this, voxelMeters, padMeters);
    }

private:
    HazeParams p_;
    Vec3 foot_;
    BBox3 box_;
};

class HazeLayer final : public VolumeLayerOf<HazeParams> {
public:
    std::string name() const override { return "haze"; }
    std::string what() const override { return "a haze around the funnel's foot"; }
    const OptionTable<HazeParams>& paramsTable() const override { return hazeTable(); }
    std::unique_ptr<DensitySource> makeSource(const SourceContext& c) const override {
        return std::make_unique<Haze>(params(*c.layers), c.shape->centreAt(c.shape->bottomY()));
    }
    PlateGain plateGain() const override { return PlateGain::Funnel; }
};

const LayerRegistration<HazeLayer> registration;

}  // namespace
}  // namespace tornado
