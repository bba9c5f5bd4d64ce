#pragma once
/// \file cache_options.h
/// Everything `tornadovdb cache` needs, as one plain struct a scene parser can fill (no OpenVDB).
/// validate() reports every bad value at once.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "tornado/fields/cloud_deck.h"
#include "tornado/fields/volume_layer.h"
#include "tornado/fields/colour_field.h"
#include "tornado/fields/funnel_density.h"
#include "tornado/fields/wind_model.h"
#include "tornado/motion/motion.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

struct FrameContext;

/// Axis that points up in the written files. Data are baked Y-up; Z only rotates the transform
/// (and the `vel` vectors with it).
enum class UpAxis { Y, Z };
/// Float storage on disk: half (default, the smaller files) or full float.
enum class Precision { Half, Float };
/// Grid compression on disk. Blosc is the fastest at a size like zip's.
enum class Compression { Blosc, Zip, None };

/// Options of one cache bake.
struct CacheOptions {
    std::string fitPath;                  ///< fit.json (required)
    std::string outDir;                   ///< output folder (created)
    std::string prefix = "tornado";       ///< files are <prefix>.<frame:04d>.vdb
    std::string frames = "all";           ///< frame spec (frame_range.h), in the fit's frame numbers

    double voxelSizeMeters = 1.0;         ///< density voxel edge, metres (> 0)
    double bandVoxels = 2;                ///< extra voxels kept around the shell's support (>= 0)
    int velocityVoxelScale = 2;           ///< vel voxel = this * density voxel (1..8; smooth field)
    DensityParams density;                ///< fBm hypertexture, layers, skirt, swirl, seed
    LayerSettings layers;                 ///< the volume layers beside the funnel (volume_layer.h: <name>.####.vdb)
    WindModel wind;                       ///< vortex model for `vel` and the swirl
    ShapeOptions shape;                   ///< pixels -> metres (funnel height 400 m by default)
    Motion motion;                        ///< rigid path + spine control applied to every frame's shape

    UpAxis up = UpAxis::Y;
    Precision precision = Precision::Half;
    Compression compression = Compression::Blosc;
    bool nanovdb = false;                 ///< also write <prefix>.<frame>.nvdb and each layer's <name>.<frame>.nvdb (NanoVDB, the .vdb's grids)
    bool mesh = false;                    ///< also write the shape exports: funnel.<frame>.obj + control_points.json
    double memoryBudgetGB = 8;            ///< refuse a frame whose grids would exceed this (GB, 1e9 bytes)
    /// `run`: warn before baking when the run's cache files would exceed this on disk (GB, 1e9
    /// bytes); past the free space of the disk (or 10x this, whichever is less) it refuses.
    double diskBudgetGB = 2;
    /// `run` with the matched view: bake `Cd` from the footage (colourOf below, per frame).
    bool plateColour = true;
    /// With plateColour: the layers that take the plate's radiance (VolumeLayer::plateRadiance:
    /// the storm base) record their Cd as the radiance the matched camera saw (Cd's
    /// `colour_role` radiance), which the render shows as it is instead of lighting it.
    bool plateRadiance = true;
    /// The colour of a frame (the footage projected around the spine): when set, every volume
    /// gets a `Cd` grid (vec3s, linear RGB). Set by the pipeline from the footage; not a setting.
    /// Called per frame for each volume (kFunnelVolume, each layer's name); may return null (no Cd there).
    std::function<std::unique_ptr<ColourField>(const FrameContext&, const std::string& volume)> colourOf;
    /// The top part of each frame's funnel the footage shows inside the cloud band, which no
    /// layer's cloud hangs over (InCloudFractions; FrameContext::inCloudFraction). Set
    /// by the pipeline; not a setting.
    InCloudFractions inCloudFraction;
    /// Density evaluation of the bake; Baseline (the reference path: slower, same voxels) is kept for
    /// the benchmark's side-by-side ratio and the equivalence tests.
    DensityEval densityEval = DensityEval::Culled;

    /// Every problem found, each naming the option, the value and what is expected.
    std::vector<std::string> validate() const;
    /// Throws UsageError listing all validate() problems (no-op when valid).
    void check() const;
};

/// The one spelling of each enum value: y, z; half, float; blosc, zip, none.
const EnumNames& upAxisNames();
const EnumNames& precisionNames();
const EnumNames& compressionNames();
/// The `cache` section's keys, ranges and flags (its shape, density and wind are the sections
/// of those names: shapeTable(), densityTable(), windTable()).
const OptionTable<CacheOptions>& cacheTable();

}  // namespace tornado
