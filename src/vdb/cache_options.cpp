#include "tornado/vdb/cache_options.h"

#include <cmath>

#include "tornado/core/error.h"

namespace tornado {

const EnumNames& upAxisNames() {
    static const EnumNames n("up axis", {"y", "z"});
    return n;
}
const EnumNames& precisionNames() {
    static const EnumNames n("precision", {"half", "float"});
    return n;
}
const EnumNames& compressionNames() {
    static const EnumNames n("grid compression", {"blosc", "zip", "none"});
    return n;
}

const OptionTable<CacheOptions>& cacheTable() {
    static const OptionTable<CacheOptions> t = [] {
        using C = CacheOptions;
        OptionTable<C> t("cache");
        t.value("prefix", &C::prefix, "file prefix: PREFIX.####.vdb", {}, "--prefix");
        t.value("voxel_size_m", &C::voxelSizeMeters, "density voxel size (m)", {0.001, 1000}, "--voxel-size");
        t.value("band_voxels", &C::bandVoxels, "extra voxels kept around the shell's support", {0, 64}, "--band");
        t.value("velocity_voxel_scale", &C::velocityVoxelScale, "vel voxel = N x density voxel", {1, 8},
                "--vel-voxel-scale");
        t.choice("up", &C::up, upAxisNames(), "up axis in the files (y: Houdini, z: Blender)", "--up");
        t.choice("precision", &C::precision, precisionNames(), "float storage on disk", "--precision");
        t.choice("compression", &C::compression, compressionNames(),
                 "grid compression on disk (under blosc the layers' files keep the active mask's compression alone)",
                 "--compression");
        t.value("nanovdb", &C::nanovdb, "also write PREFIX.####.nvdb and each layer's NAME.####.nvdb (NanoVDB: the grids of each .vdb; a Z-up file says so in its grids' maps)", {}, "--nvdb");
        t.value("mesh", &C::mesh, "also write funnel.####.obj and control_points.json", {}, "--mesh");
        t.value("plate_colour", &C::plateColour,
                "run with camera.match_footage: bake Cd (vec3s) from the footage projected around the spine");
        t.value("plate_radiance", &C::plateRadiance,
                "with plate_colour: the storm base's Cd is the radiance the matched camera saw there (the clean "
                "plate projected onto it; Cd's colour_role radiance), which the render shows as it is, so the "
                "matched view shows the footage's own base and another view the base's texture on the deck; off: "
                "Cd tints the sun and sky light it scatters");
        t.value("memory_budget_gb", &C::memoryBudgetGB, "refuse frames whose grids exceed this (GB)", {0.001, 1e4},
                "--memory-budget-gb");
        t.value("disk_budget_gb", &C::diskBudgetGB,
                "run: warn before baking when the run's cache files would take more disk than this (GB); refuse past "
                "10x this or the disk's free space",
                {0.001, 1e6});
        t.check([](const C& o, const std::string& path, std::vector<std::string>& e) {
            if (o.prefix.empty() || o.prefix.find('/') != std::string::npos)
                e.push_back(path + ".prefix '" + o.prefix + "' must be a non-empty file name without '/'");
        });
        return t;
    }();
    return t;
}

std::vector<std::string> CacheOptions::validate() const {
    std::vector<std::string> e;
    if (fitPath.empty()) e.push_back("fit: no fit.json given");
    if (outDir.empty()) e.push_back("out: no output folder given");
    cacheTable().validateInto(*this, "cache", e);
    shapeTable().validateInto(shape, "shape", e);
    densityTable().validateInto(density, "density", e);
    validateLayers(layers, e);
    windTable().validateInto(wind, "wind", e);
    return e;
}

void CacheOptions::check() const {
    const std::vector<std::string> e = validate();
    if (e.empty()) return;
    std::string msg = "invalid cache options (" + std::to_string(e.size()) + "):";
    for (const std::string& s : e) msg += "\n  " + s;
    throw UsageError(msg);
}

}  // namespace tornado
