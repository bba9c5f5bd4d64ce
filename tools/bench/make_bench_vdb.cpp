// make_bench_vdb OUT.vdb [voxelMeters]: writes a tornado-like test cache (a noisy funnel wall
// `density`, fog volume, and a counter-clockwise vortex `vel`) for the renderer benchmark, so
// the benchmark needs neither footage nor the cache stage.
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "tornado/fields/noise.h"

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: make_bench_vdb OUT.vdb [voxelMeters=0.25]\n");
        return 2;
    }
    const double voxel = argc > 2 ? std::atof(argv[2]) : 0.25;
    openvdb::initialize();
    const tornado::Fbm fbm(tornado::FbmParams{}, 11);
    auto density = openvdb::FloatGrid::create(0.f);
    auto vel = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
    for (auto g : {openvdb::GridBase::Ptr(density), openvdb::GridBase::Ptr(vel)})
        g->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
    density->setName("density");
    density->setGridClass(openvdb::GRID_FOG_VOLUME);
    vel->setName("vel");
    vel->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
    auto dAcc = density->getAccessor();
    auto vAcc = vel->getAccessor();
    // Funnel: radius 5 m at the ground to 18 m at 90 m, wall 3 m thick, fBm-eroded.
    const double height = 90, r0 = 5, r1 = 18, wall = 3;
    const int nh = int(height / voxel), nr = int((r1 + wall + 2) / voxel);
    for (int j = 0; j <= nh; ++j) {
        const double y = j * voxel, R = r0 + (r1 - r0) * std::pow(y / height, 1.5);
        for (int i = -nr; i <= nr; ++i)
            for (int k = -nr; k <= nr; ++k) {
                const double x = i * voxel, z = k * voxel, r = std::sqrt(x * x + z * z);
                const double shell = 1.0 - std::fabs(r - R) / wall;
                if (shell <= 0) continue;
                const double theta = std::atan2(z, x);
                const float n = fbm(float(R * std::cos(theta + 0.02 * y) * 0.2), float(y * 0.15),
                                    float(R * std::sin(theta + 0.02 * y) * 0.2));
                const double d = std::min(1.0, shell * (0.6 + 1.2 * n));
                const openvdb::Coord ijk(i, j, k);
                const double vt = r < R ? 60 * r / R : 60 * R / r;
                // Counter-clockwise from +Y: tangent (z, 0, -x) / r, plus 30% inflow.
                const double ir = 1.0 / (r + 1e-9);
                vAcc.setValue(ijk, openvdb::Vec3s(float(vt * (z - 0.3 * x) * ir), float(20 * shell),
                                                  float(vt * (-x - 0.3 * z) * ir)));
                if (d > 0.01) dAcc.setValue(ijk, float(d));
            }
    }
    density->setSaveFloatAsHalf(true);
    openvdb::io::File(argv[1]).write({density, vel});
    std::printf("%s: %zu density voxels, voxel %.3f m\n", argv[1], size_t(density->activeVoxelCount()), voxel);
    return 0;
}
