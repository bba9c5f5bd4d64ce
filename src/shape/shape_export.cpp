// Fitted sequence -> 3D funnels -> meshes and control points for animators.
#include "tornado/shape/shape_export.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/log.h"

#ifndef TORNADO_VERSION
#define TORNADO_VERSION "unknown"
#endif

namespace tornado {

namespace {

const FitFrame& findFrame(const FitSequence& seq, int frame) {
    auto it = std::lower_bound(seq.frames.begin(), seq.frames.end(), frame,
                               [](const FitFrame& f, int v) { return f.frame < v; });
    if (it == seq.frames.end() || it->frame != frame)
        throw InputError("frame " + std::to_string(frame) + ": not in the fit (found frames " +
                         std::to_string(seq.frames.empty() ? 0 : seq.frames.front().frame) + "-" +
                         std::to_string(seq.frames.empty() ? 0 : seq.frames.back().frame) +
                         "), expected one of its frame numbers");
    return *it;
}

/// An exclusive flock on `path` for the object's lifetime; the file is created for the lock and
/// removed again before the lock is released, so no lock file stays behind. Removing a lock file
/// races with a process waiting on it (it would lock the removed file while a third one creates a
/// new file): after taking the lock, a locker checks that `path` is still the file it locked and
/// starts again when not. The file is opened for writing because NFS clients emulate flock with
/// byte-range locks, which need it; where locks are not supported at all it warns and goes on
/// unlocked.
class ExclusiveLock {
public:
    explicit ExclusiveLock(const std::string& path) : path_(path) {
        for (;;) {
            fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
            if (fd_ < 0) throw OutputError("cannot open lock file " + path + ": " + std::strerror(errno));
            int rc;
            while ((rc = ::flock(fd_, LOCK_EX)) != 0 && errno == EINTR) {
            }
            if (rc != 0) {
                logWarn("cannot lock " + path + " (" + std::strerror(errno) + "): writing without a lock");
                return;
            }
            struct stat locked {}, named {};
            if (::fstat(fd_, &locked) == 0 && ::stat(path.c_str(), &named) == 0 && locked.st_dev == named.st_dev &&
                locked.st_ino == named.st_ino)
                return;  // the file we hold is the lock file
            ::close(fd_);  // its holder removed it while we waited: lock the current one
        }
    }
    ~ExclusiveLock() {
        ::unlink(path_.c_str());  // while still locked: a waiter then finds the file gone, retries
        ::close(fd_);             // closing releases the lock
    }
    ExclusiveLock(const ExclusiveLock&) = delete;
    ExclusiveLock& operator=(const ExclusiveLock&) = delete;

private:
    std::string path_;
    int fd_ = -1;
};

}  // namespace

double metersPerPixelFor(const FitSequence& seq, const ShapeOptions& options) {
    if (options.metersPerPixel > 0) return options.metersPerPixel;
    if (!(options.funnelHeightMeters > 0) || !std::isfinite(options.funnelHeightMeters))
        throw InputError("funnel height: found " + std::to_string(options.funnelHeightMeters) +
                         " m, expected a finite height > 0 m");
    if (seq.frames.empty()) throw InputError("fit: found no frames, expected at least one");
    // The first frame fixes the scale for the whole clip, so later frames keep their breathing.
    const FitFrame* first = &seq.frames.front();
    for (const FitFrame& f : seq.frames)
        if (!f.noFunnel) {
            first = &f;
            break;
        }
    return options.funnelHeightMeters / first->params.height;
}

ShapeOptions resolvedShapeOptions(const FitSequence& seq, const ShapeOptions& options) {
    ShapeOptions r = options;
    if (r.imageWidth == 0) r.imageWidth = seq.imageWidth;
    if (r.imageHeight == 0) r.imageHeight = seq.imageHeight;
    r.metersPerPixel = metersPerPixelFor(seq, options);
    return r;
}

FunnelShape shapeForFrame(const FitSequence& seq, const ShapeOptions& options, int frame) {
    const ShapeOptions r = resolvedShapeOptions(seq, options);
    return FunnelShape::fromFit(findFrame(seq, frame).params, r, r.metersPerPixel, frame);
}

nlohmann::json controlPointsJson(const std::vector<FunnelShape>& shapes, const std::vector<int>& frames,
                                 const ShapeOptions& resolved, const ShapeExportOptions& exportOptions) {
    TORNADO_CHECK_EQ(shapes.size(), frames.size());
    nlohmann::json j;
    j["format"] = "tornadovdb-control-points";
    j["version"] = 1;
    j["tool"] = std::string("tornadovdb ") + TORNADO_VERSION;
    j["source"] = exportOptions.source;
    j["units"] = "metres";
    j["axes"] = "Y up, ground at Y = 0, X = image x centred on the image, Z = depth";
    j["meters_per_pixel"] = resolved.metersPerPixel;
    j["funnel_height_m"] = resolved.funnelHeightMeters;
    j["depth_variation"] = resolved.depthVariation;
    j["interpolation"] = "Catmull-Rom (cubic Hermite) in Y through the levels";
    nlohmann::json out = nlohmann::json::array();
    for (size_t i = 0; i < shapes.size(); ++i) {
        nlohmann::json levels = nlohmann::json::array();
        for (const CrossSection& c : shapes[i].sections())
            levels.push_back({{"centre", {c.centre.x, c.centre.y, c.centre.z}}, {"radius", c.radius}});
        out.push_back({{"frame", frames[i]}, {"levels", levels}});
    }
    j["frames"] = out;
    return j;
}

ShapeExportResult writeShapeExports(const std::string& dir, const FitSequence& seq,
                                    const ShapeOptions& options, const std::vector<int>& frames,
                                    const ShapeExportOptions& exportOptions) {
    if (exportOptions.format != "obj" && exportOptions.format != "ply")
        throw UsageError("mesh format: found \"" + exportOptions.format + "\", expected obj or ply");
    if (exportOptions.rings < 2 || exportOptions.segments < 3)
        throw UsageError("mesh resolution: found " + std::to_string(exportOptions.rings) + " rings, " +
                         std::to_string(exportOptions.segments) +
                         " segments, expected rings >= 2 and segments >= 3");
    std::vector<int> wanted = frames;
    if (wanted.empty())
        for (const FitFrame& f : seq.frames) wanted.push_back(f.frame);
    const ShapeOptions r = resolvedShapeOptions(seq, options);
    std::vector<FunnelShape> shapes;
    for (int frame : wanted) {  // validate every frame before writing anything
        FunnelShape s = FunnelShape::fromFit(findFrame(seq, frame).params, r, r.metersPerPixel, frame);
        shapes.push_back(exportOptions.transform ? exportOptions.transform(s, frame) : s);
    }
    ensureOutputDir(dir);
    ShapeExportResult result;
    result.metersPerPixel = r.metersPerPixel;
    Progress progress("shape", wanted.size());
    for (size_t i = 0; i < wanted.size(); ++i) {
        const std::string path = framePath(dir, "funnel", wanted[i], exportOptions.format);
        writeMesh(path, loftMesh(shapes[i], exportOptions.rings, exportOptions.segments),
                  "tornadovdb " TORNADO_VERSION " frame " + std::to_string(wanted[i]) +
                      (exportOptions.source.empty() ? "" : " of " + exportOptions.source));
        result.meshes.push_back(path);
        progress.done("frame " + std::to_string(wanted[i]));
    }
    // control_points.json covers every frame of the sequence whose mesh is on disk, not only this
    // call's: a resumed run or a farm chunk (--frames) writes a subset, and several chunks may end
    // at once on a shared folder. It is rebuilt from the fit (control points are a pure function of
    // the fit, the options and the frame, and the file has one scale for all frames), listing the
    // meshes and writing inside an exclusive lock. Each writer's meshes are on disk before it takes
    // the lock, so the last writer lists every earlier writer's meshes: no interleaving loses a
    // frame, and a writer killed before this point has its frames picked up by the next one.
    result.controlPoints = (std::filesystem::path(dir) / "control_points.json").string();
    {
        const ExclusiveLock lock((std::filesystem::path(dir) / ".control_points.lock").string());
        std::vector<FunnelShape> onDisk;
        std::vector<int> onDiskFrames;
        std::vector<const FitFrame*> fits;
        for (const FitFrame& f : seq.frames) {
            const auto mine = std::find(wanted.begin(), wanted.end(), f.frame);
            if (mine != wanted.end()) {
                onDisk.push_back(shapes[size_t(mine - wanted.begin())]);
            } else if (std::filesystem::exists(framePath(dir, "funnel", f.frame, exportOptions.format))) {
                const FunnelShape s = FunnelShape::fromFit(f.params, r, r.metersPerPixel, f.frame);
                onDisk.push_back(exportOptions.transform ? exportOptions.transform(s, f.frame) : s);
            } else {
                continue;
            }
            onDiskFrames.push_back(f.frame);
            fits.push_back(&f);
        }
        nlohmann::json cp = controlPointsJson(onDisk, onDiskFrames, r, exportOptions);
        for (size_t i = 0; i < fits.size(); ++i) {
            const std::string mesh = framePath(dir, "funnel", fits[i]->frame, exportOptions.format);
            cp["frames"][i]["mesh"] = std::filesystem::path(mesh).filename().string();
            cp["frames"][i]["no_funnel"] = fits[i]->noFunnel;
            cp["frames"][i]["held"] = fits[i]->held;
        }
        writeTextFileAtomic(result.controlPoints, cp.dump(2) + "\n");
    }
    progress.finish();
    return result;
}

}  // namespace tornado
