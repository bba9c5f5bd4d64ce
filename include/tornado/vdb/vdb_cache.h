#pragma once
/// \file vdb_cache.h
/// Bakes the density and wind fields of each frame into OpenVDB grids and writes them as a VDB
/// sequence: <prefix>.<frame:04d>.vdb with a `density` fog volume (float) and a `vel` vector
/// grid (Vec3f, m/s, cell-centred, contravariant-relative), half floats + Blosc by default,
/// provenance metadata, written under a temporary name and renamed when complete. OpenVDB stays
/// inside src/vdb/; this header exposes none of it.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "tornado/core/vec.h"
#include "tornado/fields/density_source.h"
#include "tornado/fit/fit_io.h"
#include "tornado/shape/funnel_shape.h"
#include "tornado/vdb/cache_options.h"

namespace tornado {

/// What a frame bake needs besides the options: the frame's shape, time and provenance.
struct FrameContext {
    int frame = 1;                 ///< frame number (from fit.json)
    double fps = 24;               ///< frames per second of the source
    double timeSeconds = 0;        ///< frame / fps: the phase of the swirl and rise
    double metersPerPixel = 0;     ///< scale used to build `shape`
    FunnelShape shape;             ///< metres, Y up
    FunnelParams params;           ///< the frame's fit, recorded in the metadata
    bool empty = false;            ///< no funnel in this frame: write empty grids (no gaps in the sequence)
    double inCloudFraction = 0;    ///< CacheOptions::inCloudFraction of this frame (0: none)
    std::string sourceClip, fitPath;
};

/// Builds the context of one fitted frame (metres per pixel from the options or from the first
/// frame's height). Throws InputError for bad parameters.
FrameContext makeFrameContext(const CacheOptions& options, const FitSequence& seq, const FitFrame& frame);
/// Metres per pixel of a sequence: options.shape.metersPerPixel, or funnelHeightMeters divided by
/// the first fitted frame's height in pixels.
double sequenceMetersPerPixel(const CacheOptions& options, const FitSequence& seq);

/// What the frame's density sources (fields/density_source.h) are built from; `tabulate` false
/// gives sources for estimates and bounds only.
SourceContext frameSourceContext(const CacheOptions& options, const FrameContext& ctx, bool tabulate);

/// Analytic estimate of the memory (bytes) the grids of one frame need: the sum of the frame's
/// sources' estimates (density and vel grids) and of the grids' tree nodes over their boxes,
/// without allocating anything.
double estimateFrameBytes(const CacheOptions& options, const FrameContext& ctx);

/// The same estimate in parts: the frame's voxels, and its files' bytes on disk.
struct FrameEstimate {
    double densityVoxels = 0;  ///< the funnel's density
    double velVoxels = 0;      ///< its vel (and, with a colour, Cd at the same voxels)
    double extraVoxels = 0;    ///< the other volumes' density (the deck)
    double memoryBytes = 0;    ///< estimateFrameBytes
    double diskBytes = 0;      ///< the frame's VDB (and NanoVDB) files (diskBytesOf the voxels)
};
/// The voxels are the shell's band (upper estimates, as the memory budget wants them).
FrameEstimate estimateFrame(const CacheOptions& options, const FrameContext& ctx);
/// The bytes on disk of a frame of `e`'s voxels with these options (precision, Cd, NanoVDB).
double diskBytesOf(const CacheOptions& options, const FrameEstimate& e);
/// estimateFrame with the voxels measured: about `sampleLeaves` of the frame's candidate leaves
/// (every k-th) are baked as the bake bakes them, their active voxels (and the vel voxels they
/// fall in) scaled up to every candidate leaf; the disk bytes from those. A fraction of a
/// frame's bake, for what the files will weigh.
FrameEstimate sampleFrameEstimate(const CacheOptions& options, const FrameContext& ctx, size_t sampleLeaves);

/// The bytes of the internal tree nodes (OpenVDB's 5-4-3 tree: 4096^3- and 128^3-voxel nodes) a
/// grid of `voxelMeters` needs over world box `box`, an upper estimate (every node the box meets);
/// `vector` for a Vec3s grid (vel, Cd), else float. A small funnel's nodes weigh more than its
/// voxels: one top node alone is ~260 KB for a float grid.
double treeNodeBytes(const BBox3& box, double voxelMeters, bool vector);

/// One frame's grids in memory.
class BakedFrame {
public:
    BakedFrame();
    ~BakedFrame();
    BakedFrame(BakedFrame&&) noexcept;
    BakedFrame& operator=(BakedFrame&&) noexcept;

    size_t densityActiveVoxels() const;
    size_t velActiveVoxels() const;
    /// Voxels of the candidate leaves (candidate leaves x 512): the region the bake considers (the
    /// culled evaluation computes only the voxels there that the noise bounds cannot rule out).
    size_t evaluatedVoxels() const;
    /// World box (metres, Y up) covered by the active density voxels (voxel extents included).
    BBox3 densityWorldBounds() const;
    /// Bytes used by the grids in memory.
    size_t memoryBytes() const;
    /// The volumes baked besides the main one ("deck"), and their active density voxels.
    std::vector<std::string> extraVolumes() const;
    size_t extraActiveVoxels(const std::string& volume) const;

    struct Impl;
    Impl& impl() const { return *impl_; }

private:
    std::unique_ptr<Impl> impl_;
};

/// Bakes `density` (and `vel` unless withVelocity is false) for one frame: candidate leaves where
/// the shell band meets each voxel row, density evaluated over leaves in parallel (TBB), voxels
/// below the cutoff made inactive, empty leaves pruned. With options.densityEval = Culled (the
/// default) each leaf row only evaluates the voxels that the per-angle noise bounds do not prove
/// to be 0 (FunnelDensity::boxBand); the grid is bit-identical to the Baseline evaluation's.
/// Bit-identical for any thread count.
/// Throws ResourceError, before allocating the grids, when they would exceed the memory budget.
BakedFrame bakeFrame(const CacheOptions& options, const FrameContext& ctx, bool withVelocity = true);

/// Result of writing one frame.
struct CacheFrameStats {
    int frame = 0;
    std::string path;              ///< the .vdb written
    size_t densityVoxels = 0, velVoxels = 0;
    uintmax_t fileBytes = 0;       ///< size of the .vdb
    /// The frame's volume layers' files (deck.####.vdb): path, size, active density voxels, layer.
    struct ExtraFile {
        std::string path;
        uintmax_t bytes = 0;
        size_t voxels = 0;
        std::string volume;
    };
    std::vector<ExtraFile> extraFiles;
    double bakeSeconds = 0, writeSeconds = 0;
};

/// Writes <outDir>/<prefix>.<frame:04d>.vdb (and .nvdb / .obj when asked) atomically. Throws
/// OutputError naming the path on failure; no partial file is left behind.
CacheFrameStats writeFrameFiles(const CacheOptions& options, const FrameContext& ctx, const BakedFrame& baked);

/// The whole `cache` command: validates options, reads fit.json, checks every selected frame
/// against the memory budget, then bakes, writes and frees one frame at a time (memory stays
/// bounded), one progress line per frame. Returns the per-frame stats.
std::vector<CacheFrameStats> writeCache(const CacheOptions& options);

}  // namespace tornado
