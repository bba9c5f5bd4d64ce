#pragma once
// Test VDBs made in code (no dependency on the cache stage) and small helpers.
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/LevelSetUtil.h>

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "tornado/core/color.h"
#include "tornado/render/debris.h"
#include "tornado/render/renderer.h"

namespace rtest {

namespace fs = std::filesystem;
using namespace tornado::render;

/// The folders tempDir() made, removed at exit when every test passed (kept for inspection when
/// one failed).
struct TempDirs {
    std::vector<fs::path> paths;
    ~TempDirs() {
        const ::testing::UnitTest* u = ::testing::UnitTest::GetInstance();
        if (!u || u->failed_test_count() > 0) return;
        std::error_code ec;
        for (const fs::path& p : paths) fs::remove_all(p, ec);
    }
};
inline TempDirs& tempDirs() {
    static TempDirs dirs;
    return dirs;
}

/// A fresh folder under the system temp dir, one per test binary process (the pid in the name:
/// several builds' test runs at once do not share folders).
inline std::string tempDir(const std::string& name) {
    const fs::path p = fs::temp_directory_path() / ("tornado_render_test_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    tempDirs().paths.push_back(p);
    return p.string();
}

inline void writeGrids(const std::string& path, const openvdb::GridPtrVec& grids) {
    openvdb::initialize();
    openvdb::io::File(path).write(grids);
}

/// Fog-volume sphere (density 1 inside, a narrow ramp at the surface).
inline openvdb::FloatGrid::Ptr fogSphere(float radius, openvdb::Vec3f centre, float voxel) {
    openvdb::initialize();
    auto g = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(radius, centre, voxel, 3.f);
    openvdb::tools::sdfToFogVolume(*g);
    g->setName("density");
    return g;
}

/// Dense box of constant density over index bbox [lo, hi] (voxel centres), may become tiles.
inline openvdb::FloatGrid::Ptr fogBox(openvdb::Coord lo, openvdb::Coord hi, float value, float voxel) {
    openvdb::initialize();
    auto g = openvdb::FloatGrid::create(0.f);
    g->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
    g->tree().denseFill(openvdb::CoordBBox(lo, hi), value, true);
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    g->setName("density");
    return g;
}

/// A counter-clockwise (seen from +Y) Rankine vortex `vel` grid over a box around the Y axis.
inline openvdb::Vec3SGrid::Ptr vortexVel(float halfWidth, float height, float voxel) {
    openvdb::initialize();
    auto g = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
    g->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
    g->setName("vel");
    auto acc = g->getAccessor();
    const int n = int(halfWidth / voxel), h = int(height / voxel);
    for (int i = -n; i <= n; ++i)
        for (int j = 0; j <= h; ++j)
            for (int k = -n; k <= n; ++k) {
                const Vec3f p{float(i) * voxel, float(j) * voxel, float(k) * voxel};
                const Vec3f v = rankineWind(p, 0, 0, 0.2f * halfWidth, 40.f, 25.f, height);
                acc.setValue(openvdb::Coord(i, j, k), openvdb::Vec3s(v.x, v.y, v.z));
            }
    return g;
}

/// Rec.709 luma of an RGB triple in a layer.
inline float luma(const float* c) { return tornado::rec709Luminance(c[0], c[1], c[2]); }

}  // namespace rtest
