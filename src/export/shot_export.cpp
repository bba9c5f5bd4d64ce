#include "tornado/export/shot_export.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/child_process.h"
#include "tornado/core/error.h"
#include "tornado/core/log.h"
#include "tornado/render/camera.h"
#include "tornado/render/render_sequence.h"
#include "tornado/render/volume_grid.h"
#include "blender_script.h"  // kBlenderScript: tools/blender/render_tornado_vdb.py, generated

namespace fs = std::filesystem;
using nlohmann::json;

namespace tornado::exporter {

namespace {

constexpr double kDeg = 180.0 / M_PI;

using Mat3 = std::array<std::array<double, 3>, 3>;

/// Nuke's ZXY Euler angles (degrees) of rotation R = Ry(ry) Rx(rx) Rz(rz).
Vec3 zxyDegrees(const Mat3& r) {
    const double rx = std::asin(std::clamp(-r[1][2], -1.0, 1.0));
    double ry = 0, rz = 0;
    if (std::abs(r[1][2]) < 1 - 1e-12) {
        ry = std::atan2(r[0][2], r[2][2]);
        rz = std::atan2(r[1][0], r[1][1]);
    } else {  // looking straight up or down: z and y turn about the same axis
        ry = std::atan2(-r[2][0], r[0][0]);
    }
    return {rx * kDeg, ry * kDeg, rz * kDeg};
}

/// One frame's render camera as a DCC camera.
DccCamera dccCamera(const render::Camera& cam, int frame, bool upZ, double apertureMm) {
    const int W = cam.width(), H = cam.height();
    const render::Mat44 w2c = cam.worldToCamera();  // row vectors: columns are the turned axes
    Vec3 axis[3];                                    // right, up, forward
    for (int c = 0; c < 3; ++c) axis[c] = {w2c[0][c], w2c[1][c], w2c[2][c]};
    const render::Vec3f eye = cam.eye();
    Vec3 cols[4] = {axis[0], axis[1], axis[2] * -1.0, {eye.x, eye.y, eye.z}};
    if (upZ)  // the cache's Z-up files: (x, y, z) -> (x, -z, y)
        for (Vec3& v : cols) v = {v.x, -v.z, v.y};
    DccCamera d;
    d.frame = frame;
    Mat3 r{};
    for (int c = 0; c < 4; ++c) {
        const double v[3] = {cols[c].x, cols[c].y, cols[c].z};
        for (int i = 0; i < 3; ++i) {
            d.cameraToWorld[size_t(i)][size_t(c)] = v[i];
            if (c < 3) r[size_t(i)][size_t(c)] = v[i];
        }
    }
    d.cameraToWorld[3] = {0, 0, 0, 1};
    d.position = cols[3];
    d.rotationZxyDegrees = zxyDegrees(r);
    // The image motion q = s R p + t after the pinhole: its roll is in the axes above, its zoom
    // scales the focal length and it moves the principal point to the image of the centre.
    const Affine2& m = cam.rasterMotion();
    const double s = m.scale();
    const Point2 pp = m({0.5 * W, 0.5 * H});
    d.focalPixels = s * cam.focalPixels();
    d.focalMm = d.focalPixels * apertureMm / W;
    d.principalX = pp.x;
    d.principalY = pp.y;
    // A lens shift moves the frustum: the image's content the other way.
    d.shiftX = -(pp.x - 0.5 * W) / W;
    d.shiftY = (pp.y - 0.5 * H) / W;
    d.hFovDegrees = 2 * std::atan(0.5 * W / d.focalPixels) * kDeg;
    d.vFovDegrees = 2 * std::atan(0.5 * H / d.focalPixels) * kDeg;
    return d;
}

/// The image motion of a camera is a similarity (zoom, roll, shift), so a pinhole carries it.
bool isSimilarity(const Affine2& a) {
    const double s = a.scale(), tol = 1e-6 * std::max(1.0, s);
    return std::abs(a.m[0] - a.m[4]) < tol && std::abs(a.m[1] + a.m[3]) < tol;
}

json vec(const Vec3& v) { return json::array({v.x, v.y, v.z}); }
json vec(const render::Vec3f& v) { return json::array({v.x, v.y, v.z}); }

std::string fmt(double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.9g", std::abs(v) < 5e-13 ? 0.0 : v);
    return b;
}

/// The cache's files of the frame: each must exist and be whole before anything is written.
void checkCacheFrames(const SceneView& view) {
    std::vector<std::string> patterns{view.job.vdb};
    patterns.insert(patterns.end(), view.job.volumes.begin(), view.job.volumes.end());
    for (int f : view.frames)
        for (const std::string& p : patterns) {
            const std::string path = render::expandFramePattern(p, f);
            if (!fs::exists(path))
                throw InputError("frame " + std::to_string(f) + " of the cache is missing: " + path +
                                 " does not exist (the shot has frames " + std::to_string(view.frames.front()) + "-" +
                                 std::to_string(view.frames.back()) +
                                 "; tornadovdb run SCENE --only cache bakes them); nothing was exported");
            if (const std::string why = render::vdbFileProblem(path); !why.empty())
                throw InputError("frame " + std::to_string(f) + " of the cache is not whole: " + why +
                                 "; nothing was exported");
        }
}

/// "cache/tornado.####.vdb" as "cache/tornado.%04d.vdb" (Houdini's $F4, Nuke's and Blender's %04d).
std::string printfPattern(const std::string& hashes) {
    const size_t a = hashes.find('#');
    if (a == std::string::npos) return hashes;
    size_t b = a;
    while (b < hashes.size() && hashes[b] == '#') ++b;
    return hashes.substr(0, a) + "%0" + std::to_string(b - a) + "d" + hashes.substr(b);
}

std::string absolute(const std::string& p) { return fs::absolute(p).lexically_normal().string(); }

/// The Blender script: our Blender importer with the shot document in it.
std::string blenderScript(const json& shot) {
    const std::string doc = shot.dump(1);
    if (doc.find("'''") != std::string::npos)
        throw InputError("the shot's paths hold ''' and cannot be written into a Python string: " + doc.substr(0, 200));
    const std::string marker = "EMBEDDED_SHOT = None";
    std::string script = kBlenderScript;
    const size_t at = script.find(marker);
    TORNADO_CHECK(at != std::string::npos);
    return script.replace(at, marker.size(), "EMBEDDED_SHOT = r'''" + doc + "'''");
}

/// The Blender to run: TORNADO_BLENDER, else `blender` when it is on the PATH; "" when none.
std::string blenderProgram() {
    if (const char* b = std::getenv("TORNADO_BLENDER"); b && *b) return b;
    const char* path = std::getenv("PATH");
    std::string dirs = path ? path : "";
    size_t start = 0;
    while (start <= dirs.size()) {
        const size_t end = std::min(dirs.find(':', start), dirs.size());
        const fs::path candidate = fs::path(dirs.substr(start, end - start)) / "blender";
        std::error_code ec;
        if (end > start && fs::exists(candidate, ec) && access(candidate.c_str(), X_OK) == 0) return candidate.string();
        start = end + 1;
    }
    return "";
}

/// Runs Blender headless on `script` to save `blend` (under a temporary name, renamed when
/// Blender has finished without error).
void saveBlend(const std::string& blender, const std::string& script, const std::string& blend) {
    AtomicFile out(blend);
    std::string error;
    const std::vector<std::string> argv{blender, "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1",
                                        "-P", script, "--", "--save", out.tempPath()};
    std::unique_ptr<ChildProcess> child = ChildProcess::start(argv, ChildProcess::Pipe::ToStdin, "blender", error);
    if (!child) throw OutputError(blend + ": Blender ('" + blender + "') could not be started: " + error);
    child->closePipe();
    if (const std::string why = child->wait(); !why.empty()) throw OutputError(blend + ": " + why);
    if (!fs::exists(out.tempPath())) throw OutputError(blend + ": Blender ended without saving the file");
    out.commit();
}

}  // namespace

ShotCameras shotCameras(const SceneView& view, bool upZ) {
    const render::RenderOptions& o = view.job.options;
    if (o.camera.projection != render::Projection::Perspective)
        throw InputError("render.camera.projection is orthographic: export writes perspective cameras only");
    ShotCameras out;
    out.width = o.width;
    out.height = o.height;
    out.apertureMm[0] = o.camera.filmWidthMm > 0 ? o.camera.filmWidthMm : 36;
    out.apertureMm[1] = out.apertureMm[0] * o.height / o.width;
    BBox3 framing;
    if (o.camera.autoFrame) {
        // What the render frames: the sequence's first frame on disk.
        const std::string first = render::expandFramePattern(view.job.vdb, view.frames.front());
        framing = render::sequenceFraming(view.job, view.frames.front(),
                                          render::loadVdbFrame(first, o.medium.gridName, "", o.medium.sampler,
                                                               o.medium.up)
                                              .framing);
    }
    bool warned = false;
    for (int f : view.frames) {
        const render::Camera cam = render::frameCamera(view.job, f, framing);
        if (!warned && !isSimilarity(cam.rasterMotion())) {
            logWarn("export: frame " + std::to_string(f) +
                    "'s camera motion is not a similarity (it shears or stretches the image); the exported camera "
                    "keeps its zoom, roll and shift");
            warned = true;
        }
        out.frames.push_back(dccCamera(cam, f, upZ, out.apertureMm[0]));
    }
    return out;
}

json shotJson(const Scene& scene, const SceneView& view, const ShotCameras& cams, bool upZ) {
    const render::RenderOptions& o = view.job.options;
    const std::string first = render::expandFramePattern(view.job.vdb, view.frames.front());
    json j;
    j["format"] = "tornadovdb-shot";
    j["version"] = 1;
    j["scene"] = scene.name;
    j["units"] = "metres";
    j["up_axis"] = upZ ? "z" : "y";
    j["handedness"] = "right";
    j["camera_axes"] = "the camera looks down its local -Z, +Y up, +X right";
    j["fps"] = view.fps;
    j["frame_range"] = {view.frames.front(), view.frames.back()};
    j["frames"] = view.frames;
    j["footage_camera"] = view.matched;
    j["handheld"] = view.handheld;
    j["resolution"] = {cams.width, cams.height};
    j["pixel_aspect"] = 1.0;
    j["aperture_mm"] = {cams.apertureMm[0], cams.apertureMm[1]};
    j["film_fit"] = "horizontal";
    // The volumes with what our renderer does with them: extinction per metre per unit of the grid.
    const float sigma = (o.medium.sigmaS.x + o.medium.sigmaA.x + o.medium.sigmaS.y + o.medium.sigmaA.y +
                         o.medium.sigmaS.z + o.medium.sigmaA.z) / 3.f;
    const float calibration = render::densityCalibration(view.job, first, 0);
    json volumes = json::array();
    volumes.push_back({{"name", "tornado"},
                       {"pattern", absolute(view.job.vdb)},
                       {"printf_pattern", printfPattern(absolute(view.job.vdb))},
                       {"grids", render::vdbFileInfo(first).grids},
                       {"extinction_per_unit_density", calibration * sigma}});
    for (size_t i = 0; i < view.job.volumes.size(); ++i) {
        const std::string& v = view.job.volumes[i];
        const std::string name = i < view.layerPatterns.size() ? view.layerPatterns[i].first
                                                               : fs::path(v).stem().stem().string();
        const render::VdbFileInfo info = render::vdbFileInfo(render::expandFramePattern(v, view.frames.front()));
        volumes.push_back({{"name", name},
                           {"pattern", absolute(v)},
                           {"printf_pattern", printfPattern(absolute(v))},
                           {"grids", info.grids},
                           {"radiance_grids", info.radianceGrids},
                           {"extinction_per_unit_density", sigma}});
    }
    j["volumes"] = volumes;
    j["sky"] = {{"horizon", vec(o.sky.horizon)}, {"zenith", vec(o.sky.zenith)}, {"visible", o.sky.visible}};
    Vec3 sun = o.sun.direction;
    if (upZ) sun = {sun.x, -sun.z, sun.y};
    j["sun"] = {{"direction_to_sun", vec(normalize(sun))}, {"colour", vec(o.sun.color)}, {"intensity", o.sun.intensity}};
    if (!view.job.plate.empty()) {
        // The clean plate (the footage without its funnel) when every frame has one: an output
        // frame shows its own clip frame unless the shot is an extension's.
        const std::string& clean = view.job.cleanPlate;
        const bool cleanAll = !clean.empty() && view.job.plateFrames.empty() &&
                              std::all_of(view.frames.begin(), view.frames.end(), [&](int f) {
                                  return std::filesystem::exists(render::expandFramePattern(clean, f));
                              });
        const std::string& path = cleanAll ? clean : view.job.plate;
        const bool sequence = path.find('#') != std::string::npos || path.find('%') != std::string::npos;
        j["plate"] = {{"path", absolute(path)}, {"kind", sequence ? "sequence" : "movie"},
                      {"first_frame", view.frames.front()}, {"clean", cleanAll},
                      {"footage", absolute(view.job.plate)}};
    }
    json frames = json::array();
    for (const DccCamera& d : cams.frames) {
        json m = json::array();
        for (const auto& row : d.cameraToWorld) m.push_back(row);
        frames.push_back({{"frame", d.frame},
                          {"camera_to_world", m},
                          {"position", vec(d.position)},
                          {"rotation_zxy_deg", vec(d.rotationZxyDegrees)},
                          {"focal_mm", d.focalMm},
                          {"focal_px", d.focalPixels},
                          {"principal_point_px", {d.principalX, d.principalY}},
                          {"shift", {d.shiftX, d.shiftY}},
                          {"fov_deg", {d.hFovDegrees, d.vFovDegrees}}});
    }
    j["cameras"] = frames;
    return j;
}

std::string chanText(const ShotCameras& cams) {
    std::string s;
    for (const DccCamera& d : cams.frames) {
        const Vec3& p = d.position;
        const Vec3& r = d.rotationZxyDegrees;
        s += std::to_string(d.frame) + "\t" + fmt(p.x) + "\t" + fmt(p.y) + "\t" + fmt(p.z) + "\t" + fmt(r.x) + "\t" +
             fmt(r.y) + "\t" + fmt(r.z) + "\t" + fmt(d.vFovDegrees) + "\n";
    }
    return s;
}

std::string lensText(const ShotCameras& cams) {
    std::string s = "# tornadovdb export: the lens of camera.chan, per frame (" + std::to_string(cams.width) + "x" +
                    std::to_string(cams.height) +
                    " px, pixel aspect 1)\n# frame focal_mm haperture_mm vaperture_mm win_translate_x win_translate_y\n";
    for (const DccCamera& d : cams.frames)
        s += std::to_string(d.frame) + "\t" + fmt(d.focalMm) + "\t" + fmt(cams.apertureMm[0]) + "\t" +
             fmt(cams.apertureMm[1]) + "\t" + fmt(-2 * d.shiftX) + "\t" + fmt(-2 * d.shiftY) + "\n";
    return s;
}

ExportReport exportShot(const Scene& scene, const ExportJob& job) {
    const auto t0 = std::chrono::steady_clock::now();
    if (!job.blender && !job.chan && !job.json)
        throw UsageError("export: say what to write: --blender, --chan and/or --json");
    const SceneView view = sceneView(scene);
    checkCacheFrames(view);
    ExportReport report;
    if (!view.matched) {
        report.plainCamera = true;
        logWarn("export " + scene.file + ": the scene has no footage camera (camera.match_footage is off): the "
                "exported camera is render.camera's, the same every frame");
    }
    // The camera in the files' own axes (a Z-up cache's, from its up_axis).
    const bool upZ = render::vdbFileInfo(render::expandFramePattern(view.job.vdb, view.frames.front())).zUp;
    const ShotCameras cams = shotCameras(view, upZ);
    const json shot = shotJson(scene, view, cams, upZ);
    ensureOutputDir(job.outDir);
    const auto put = [&](const std::string& name, const std::string& text) {
        const std::string path = (fs::path(job.outDir) / name).string();
        writeTextFileAtomic(path, text);
        report.outputs.push_back(path);
        return path;
    };
    if (job.chan) {
        put("camera.chan", chanText(cams));
        put("camera.lens.txt", lensText(cams));
    }
    if (job.json) put("shot.json", shot.dump(1) + "\n");
    if (job.blender) {
        const std::string script = put("shot_blender.py", blenderScript(shot));
        const std::string blender = job.runBlender ? blenderProgram() : "";
        if (blender.empty()) {
            report.blendSkipped = true;
            if (job.runBlender)
                logWarn("export: no Blender found (blender on the PATH, or TORNADO_BLENDER): wrote " + script +
                        " alone; blender -b -P " + script + " -- --save shot.blend makes the .blend");
        } else {
            const std::string blend = (fs::path(job.outDir) / "shot.blend").string();
            saveBlend(blender, script, blend);
            report.outputs.push_back(blend);
        }
    }
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return report;
}

}  // namespace tornado::exporter
