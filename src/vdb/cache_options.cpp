#include "tornado/vdb/cache_options.h"

#include <cmath>

#include "tornado/core/error.h"

namespace tornado {

std::vector<std::string> CacheOptions::validate() const {
    std::vector<std::string> e;
    auto bad = [&](const std::string& key, double v, const char* expected) {
        e.push_back(key + " = " + std::to_string(v) + ", expected " + expected);
    };
    if (fitPath.empty()) e.push_back("fit: no fit.json given");
    if (outDir.empty()) e.push_back("out: no output folder given");
    if (prefix.empty() || prefix.find('/') != std::string::npos)
        e.push_back("prefix = '" + prefix + "', expected a non-empty file name without '/'");
    if (!(voxelSizeMeters > 0 && voxelSizeMeters < 1e4)) bad("voxel_size", voxelSizeMeters, "in (0, 1e4) m");
    if (!(bandVoxels >= 0 && bandVoxels <= 64)) bad("band", bandVoxels, "in [0, 64] voxels");
    if (velocityVoxelScale < 1 || velocityVoxelScale > 8) bad("vel_voxel_scale", velocityVoxelScale, "in 1..8");
    if (!(shape.funnelHeightMeters > 0 && shape.funnelHeightMeters < 1e5))
        bad("funnel_height", shape.funnelHeightMeters, "in (0, 1e5) m");
    if (!(shape.metersPerPixel >= 0 && std::isfinite(shape.metersPerPixel)))
        bad("meters_per_pixel", shape.metersPerPixel, ">= 0 (0 = from funnel_height)");
    if (!(memoryBudgetGB > 0 && memoryBudgetGB < 1e5)) bad("memory_budget_gb", memoryBudgetGB, "in (0, 1e5) GB");
    for (const std::string& s : density.validate("density")) e.push_back(s);
    for (const std::string& s : wind.validate("wind")) e.push_back(s);
    return e;
}

void CacheOptions::check() const {
    const std::vector<std::string> e = validate();
    if (e.empty()) return;
    std::string msg = "invalid cache options (" + std::to_string(e.size()) + "):";
    for (const std::string& s : e) msg += "\n  " + s;
    throw UsageError(msg);
}

UpAxis parseUpAxis(const std::string& s) {
    if (s == "y") return UpAxis::Y;
    if (s == "z") return UpAxis::Z;
    throw UsageError("unknown up axis '" + s + "', expected one of: y, z");
}
Precision parsePrecision(const std::string& s) {
    if (s == "half") return Precision::Half;
    if (s == "float") return Precision::Float;
    throw UsageError("unknown precision '" + s + "', expected one of: half, float");
}
Compression parseCompression(const std::string& s) {
    if (s == "blosc") return Compression::Blosc;
    if (s == "zip") return Compression::Zip;
    if (s == "none") return Compression::None;
    throw UsageError("unknown compression '" + s + "', expected one of: blosc, zip, none");
}
std::string upAxisName(UpAxis a) { return a == UpAxis::Y ? "y" : "z"; }
std::string precisionName(Precision p) { return p == Precision::Half ? "half" : "float"; }
std::string compressionName(Compression c) {
    return c == Compression::Blosc ? "blosc" : (c == Compression::Zip ? "zip" : "none");
}

}  // namespace tornado
