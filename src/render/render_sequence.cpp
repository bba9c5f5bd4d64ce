#include "tornado/render/render_sequence.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <regex>

#include "tornado/core/atomic_file.h"
#include "tornado/core/color.h"
#include "tornado/core/error.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/interrupt.h"
#include "tornado/core/log.h"
#include "tornado/footage/footage.h"
#include "tornado/render/debris.h"
#include "tornado/render/exr_output.h"
#include "tornado/render/renderer.h"
#include "tornado/render/sequence_writer.h"

namespace tornado::render {
namespace fs = std::filesystem;

std::string expandFramePattern(const std::string& pattern, int frame) {
    const size_t a = pattern.find('#');
    if (a == std::string::npos) return pattern;
    size_t b = a;
    while (b < pattern.size() && pattern[b] == '#') ++b;
    std::string num = std::to_string(frame);
    if (num.size() < b - a) num = std::string(b - a - num.size(), '0') + num;
    return pattern.substr(0, a) + num + pattern.substr(b);
}

namespace {

// Frames present on disk for a '#' pattern: {min, max}; {0, -1} when none.
std::pair<int, int> framesOnDisk(const std::string& pattern) {
    const fs::path p(pattern);
    const std::string name = p.filename().string();
    const size_t a = name.find('#'), b = name.find_last_of('#');
    if (a == std::string::npos) return {0, -1};
    const std::regex re(std::regex_replace(name.substr(0, a), std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)") +
                        "(\\d+)" +
                        std::regex_replace(name.substr(b + 1), std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)"));
    int lo = 0, hi = -1;
    std::error_code ec;
    const fs::path dir = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        std::smatch m;
        const std::string fn = e.path().filename().string();
        if (!std::regex_match(fn, m, re)) continue;
        const int f = std::stoi(m[1].str());
        if (hi < lo) lo = hi = f;
        lo = std::min(lo, f);
        hi = std::max(hi, f);
    }
    return {lo, hi};
}

/// Every other volume has every frame (before any is rendered).
void checkVolumeFrames(const RenderJob& job, const std::vector<int>& frames) {
    for (const std::string& v : job.volumes)
        for (int f : frames) {
            const std::string path = expandFramePattern(v, f);
            if (!fs::exists(path))
                throw InputError("frame " + std::to_string(f) + " of the volume '" + v + "' is missing: " + path +
                                 " does not exist");
        }
}

std::vector<int> resolveFrames(const RenderJob& job) {
    if (job.vdb.find('#') == std::string::npos) {
        int frame = 1;
        std::smatch m;
        const std::string stem = fs::path(job.vdb).stem().string();
        if (job.frame > 0) frame = job.frame;
        else if (std::regex_search(stem, m, std::regex(R"((\d+)$)"))) frame = std::stoi(m[1].str());
        checkVolumeFrames(job, {frame});
        return {frame};
    }
    const auto [lo, hi] = framesOnDisk(job.vdb);
    const std::string spec = job.frames.empty() ? "all" : job.frames;
    const bool open = spec == "all" || spec.back() == '-';
    if (open && hi < lo) throw InputError("no VDB files match '" + job.vdb + "'");
    std::vector<int> frames = open ? parseFrameSpec(spec, hi, job.vdb, lo) : parseFrameSpec(spec, 99999999, job.vdb, 0);
    for (int f : frames) {
        const std::string path = expandFramePattern(job.vdb, f);
        if (!fs::exists(path))
            throw InputError("frame " + std::to_string(f) + " of '" + job.vdb + "' is missing: " + path +
                             " does not exist" + (hi >= lo ? " (found frames " + std::to_string(lo) + "-" +
                                                                std::to_string(hi) + " with gaps?)" : ""));
    }
    checkVolumeFrames(job, frames);
    return frames;
}

/// The wind that carries debris at a frame: its `vel` grid, or (a cache without one) a Rankine
/// vortex fitted to the sequence's first frame, the same for every frame.
WindFunction windOf(const std::optional<VelocityField>& vel, const BBox3& anchorBounds) {
    if (vel) {
        const VelocityField v = *vel;
        return [v](const Vec3f& p) { return v(p); };
    }
    const BBox3& b = anchorBounds;
    if (b.empty()) return [](const Vec3f&) { return Vec3f{}; };
    const float cx = float(0.5 * (b.min.x + b.max.x)), cz = float(0.5 * (b.min.z + b.max.z));
    const float core = float(0.15 * std::fmax(b.max.x - b.min.x, b.max.z - b.min.z));
    const float top = float(b.max.y);
    return [=](const Vec3f& p) { return rankineWind(p, cx, cz, core, 50.f, 25.f, top); };
}

/// The debris of a sequence. It starts at the sequence's first frame on disk (`anchor`) and the
/// step into frame g always uses frame g - 1's wind, whichever frames this process renders, so
/// farm chunks, strided and resumed renders put every particle where one uninterrupted render
/// of the whole sequence does.
struct DebrisState {
    std::vector<TriangleMesh> meshes;
    std::unique_ptr<DebrisSystem> system;
    BBox3 anchorBounds;
    int windFrame = 0;  // the frame `wind` belongs to
    WindFunction wind;
};

void advanceDebris(DebrisState& d, const RenderOptions& o, const RenderJob& job, const VdbFrame& vdb, int frame) {
    if (o.debris.count == 0) return;
    const bool sequence = job.vdb.find('#') != std::string::npos;
    const std::string& velName = o.medium.velocityGridName;
    if (!d.system) {
        int anchor = sequence ? framesOnDisk(job.vdb).first : frame;
        if (anchor > frame || (anchor != frame && !fs::exists(expandFramePattern(job.vdb, anchor)))) anchor = frame;
        VdbFrame first;
        if (anchor != frame) first = loadVdbFrame(expandFramePattern(job.vdb, anchor), o.medium.gridName, velName, o.medium.sampler, o.medium.up);
        const VdbFrame& a = anchor == frame ? vdb : first;
        d.anchorBounds = a.density.bounds();
        d.meshes = builtinDebrisMeshes();
        for (const std::string& f : o.debris.objFiles) d.meshes.push_back(loadObjMesh(f));
        // On the ground around the funnel's foot (the lowest 10 m of the first frame's volume).
        const DebrisSpawn spawn = debrisSpawn(a.density, o.debris.spawnRadiusMeters, float(o.ground.heightMeters));
        const int pre = int(std::ceil(o.debris.preRollSeconds * o.debris.fps));
        d.system = std::make_unique<DebrisSystem>(o.debris, o.seed, spawn.contact, spawn.radius, int(d.meshes.size()),
                                                  anchor - pre, float(o.ground.heightMeters));
        d.wind = windOf(a.velocity, d.anchorBounds);
        d.windFrame = anchor;
        while (d.system->frame() < anchor) d.system->advanceFrame(d.wind);
    }
    while (d.system->frame() < frame) {
        const int from = d.system->frame();  // stepping into from + 1 uses frame from's wind
        if (from != d.windFrame) {
            const std::string path = sequence ? expandFramePattern(job.vdb, from) : "";
            if (!path.empty() && fs::exists(path))  // a frame this process skips: its wind only
                d.wind = windOf(loadVelocityField(path, velName, o.medium.up), d.anchorBounds);
            d.windFrame = from;  // a frame missing from disk keeps the wind before it
        }
        d.system->advanceFrame(d.wind);
    }
    if (d.windFrame != frame) {
        d.wind = windOf(vdb.velocity, d.anchorBounds);
        d.windFrame = frame;
    }
}

std::unique_ptr<GeometryScene> buildGeometry(const RenderOptions& o, const DebrisState& d, const Camera& cam) {
    if (!o.ground.enabled && !d.system) return nullptr;  // no Embree device for volume-only renders
    auto g = std::make_unique<GeometryScene>();
    if (o.ground.enabled) g->setGround(float(o.ground.heightMeters), 20000.f, cam.eye().x, cam.eye().z);
    if (d.system) {
        std::vector<int> proto;
        for (const TriangleMesh& m : d.meshes) proto.push_back(g->addPrototype(m));
        for (size_t i = 0; i < d.system->particles().size(); ++i) {
            if (!d.system->released(i)) continue;
            const DebrisParticle& p = d.system->particles()[i];
            Xform x = d.system->xform(i);
            // At least debris.min_pixels long as this camera sees it.
            const float depth = cam.depth(x.translation);
            const double least = o.debris.minPixels * cam.metersPerPixelAt(depth);
            if (depth > 0 && p.scale > 0 && least > p.scale)
                for (Vec3f& c : x.columns) c = c * float(least / p.scale);
            g->addInstance(proto[size_t(p.mesh)], x);
        }
    }
    g->commit();
    return g;
}

std::string modeName(const MediumOptions& m) {
    if (m.mode == VolumeMode::Reference) return "reference";
    return m.shadow == ShadowMode::Cache ? "march+cache" : "march+shadowrays";
}

/// The clip frame output frame f's plate is (RenderJob::plateFrames, else f), in the clip.
int plateFrameOf(const RenderJob& job, const Footage& plate, int f) {
    return clipFrameFor(f, plate.frameNumbers(), job.plateFrames);
}

/// `base` moved by `motion[key]` (RenderJob::viewMotion, plateMotion), or `base` as it is.
CameraOptions movedCamera(const CameraOptions& base, const std::map<int, Affine2>& motion, int key, int motionWidth) {
    const auto it = motion.find(key);
    return it == motion.end() ? base : movedCamera(base, it->second, motionWidth);
}

/// Frame f's volumes: the main one from `vdb` (at the sequence's calibration), the job's others
/// (the volume layers) read for f, with the layer and plate gain each file records.
FrameScene volumesOf(const RenderJob& job, int f, const VdbFrame& vdb, float calibration) {
    const RenderOptions& o = job.options;
    FrameScene scene;
    scene.frame = f;
    scene.density = vdb.density;
    scene.colour = vdb.colour;
    scene.densityScale = calibration;
    for (const std::string& v : job.volumes) {
        VdbFrame other = loadVdbFrame(expandFramePattern(v, f), "", "", VolumeSampler::Blocks, VolumeUp::Auto,
                                      o.medium.colourGridName);
        scene.volumes.push_back(other.density);
        scene.volumeColours.push_back(other.colour);
        scene.volumeNames.push_back(other.layer.empty() ? fs::path(v).stem().stem().string() : other.layer);
        scene.volumeGainKinds.push_back(plateGainOf(other.plateGain));
    }
    return scene;
}

/// Whether two cameras see the same view (the plate's camera is the render's).
bool sameView(const CameraOptions& a, const CameraOptions& b) {
    const auto near = [](const Vec3& p, const Vec3& q) {
        return std::abs(p.x - q.x) + std::abs(p.y - q.y) + std::abs(p.z - q.z) < 1e-6 * (1 + length(p));
    };
    return a.projection == b.projection && a.autoFrame == b.autoFrame && near(a.position, b.position) &&
           near(a.lookAt, b.lookAt) && near(a.up, b.up) && std::abs(a.fovDegrees - b.fovDegrees) < 1e-9 &&
           a.focalLengthMm == b.focalLengthMm && a.filmWidthMm == b.filmWidthMm;
}

/// medium.match_plate's gains on the volumes' light.
struct PlateGains {
    float funnel = 1;   ///< the main volume's (FrameScene::volumeGain)
    float volumes = 1;  ///< the volume layers' that take their own (FrameScene::volumesGain)
};

/// medium.match_plate: the gain on the main volume's light that makes its mean luminance where
/// its own alpha passes 0.5 the plate's in the same pixels, and the gain on the volume layers
/// that take their own (PlateGain::Own: the storm deck) that does the same where they cover the
/// view alone (their alpha past 0.95,
/// the funnel's under 0.02: the storm base and the cloud above it). `scene` without geometry is
/// rendered through the (fixed, not auto-framed) camera at a quarter of the size, one sample; the
/// background seen through a volume is kept as it is: gain = (plate - (beauty - volume)) / volume,
/// clamped to [1/4, 4]. `viewToPlate` takes the view's pixels (at the plate's size) to the
/// plate's: the two cameras are one pinhole with their own image motions.
PlateGains plateExposure(FrameScene scene, const RenderOptions& o, const CameraOptions& view, const ImageF& plate,
                         const Affine2& viewToPlate, int frame) {
    RenderOptions lo = o;
    lo.width = std::max(16, o.width / 4);
    lo.height = std::max(9, o.height / 4);
    lo.samples = 1;
    lo.debris.count = 0;
    scene.geometry = nullptr;
    scene.plate = nullptr;
    scene.volumeGain = 1;
    scene.volumesGain = 1;
    const Camera small(view, lo.width, lo.height, BBox3{});
    Framebuffer fb = renderFrame(scene, small, lo, nullptr);
    struct Sums {
        double P = 0, B = 0, V = 0;
        size_t n = 0;
    } funnel, others;
    for (int y = 0; y < fb.height; ++y)
        for (int x = 0; x < fb.width; ++x) {
            const size_t i = size_t(y) * fb.width + x;
            const float a = fb.mainAlpha.empty() ? fb.volume[4 * i + 3] : fb.mainAlpha[i];
            Sums* s = a > 0.5f ? &funnel : nullptr;
            if (!s && !fb.mainAlpha.empty() && a < 0.02f && fb.volume[4 * i + 3] > 0.95f) s = &others;
            if (!s) continue;
            // The view's pixel in the plate's pixels, then where the plate's camera saw it.
            const Point2 at = viewToPlate({(x + 0.5) * plate.width() / fb.width, (y + 0.5) * plate.height() / fb.height});
            const int px = std::clamp(int(at.x), 0, plate.width() - 1), py = std::clamp(int(at.y), 0, plate.height() - 1);
            const float* q = &plate.data()[(size_t(py) * plate.width() + px) * plate.channels()];
            s->P += luminance(Vec3f{q[0], q[1], q[2]});
            s->B += luminance(Vec3f{fb.beauty[4 * i], fb.beauty[4 * i + 1], fb.beauty[4 * i + 2]});
            s->V += luminance(Vec3f{fb.volume[4 * i], fb.volume[4 * i + 1], fb.volume[4 * i + 2]});
            ++s->n;
        }
    PlateGains g;
    const auto gainOf = [&](const Sums& s, const char* what, float& out) {
        if (s.n < 4 || !(s.V > 0)) {
            logWarn(std::string("render: match_plate: ") + what + " covers " + std::to_string(s.n) +
                    " pixels of frame " + std::to_string(frame) + " at a quarter of the size; its light is left as it is");
            return;
        }
        out = float(std::clamp((s.P - (s.B - s.V)) / s.V, 0.25, 4.0));
        char line[240];
        std::snprintf(line, sizeof line,
                      "render: %s's light x %.3f to match the plate where it covers frame %d "
                      "(mean luminance %.4f there, the plate's %.4f)",
                      what, out, frame, s.B / double(s.n), s.P / double(s.n));
        logInfo(line);
    };
    gainOf(funnel, "the funnel", g.funnel);
    std::string own;  // the layers of their own gain, by name ("the deck")
    for (size_t vi = 0; vi < scene.volumes.size(); ++vi)
        if ((vi < scene.volumeGainKinds.size() ? scene.volumeGainKinds[vi] : PlateGain::Own) == PlateGain::Own &&
            !scene.radianceOf(vi))  // shown as the plate has it: no light to scale
            own += (own.empty() ? "the " : " and the ") + (vi < scene.volumeNames.size() ? scene.volumeNames[vi] : "volume");
    if (!own.empty()) gainOf(others, own.c_str(), g.volumes);
    return g;
}

/// The gains every frame of `job` renders with: medium.exposure, times medium.match_plate's
/// (plateExposure) from the sequence's first frame on disk when the job's view is the plate's
/// camera. `scene` and `plateImage` are frame f's (f's own are used when f is that frame).
PlateGains sequenceGains(const RenderJob& job, Footage* plate, const ImageF& plateImage, int f, const FrameScene& scene,
                         float calibration) {
    const RenderOptions& o = job.options;
    PlateGains out;
    out.funnel = std::exp2(o.medium.exposure);
    if (!plate || !o.medium.matchPlate || o.camera.autoFrame || !sameView(o.camera, *job.plateCamera)) return out;
    int anchor = job.vdb.find('#') != std::string::npos ? framesOnDisk(job.vdb).first : f;
    const std::string anchorPath = expandFramePattern(job.vdb, anchor);
    if (!fs::exists(anchorPath)) anchor = f;
    // The anchor's view and plate cameras: one pinhole, each with its image motion.
    const int g = plateFrameOf(job, *plate, anchor);
    const Affine2 none;
    const auto motionOf = [&](const std::map<int, Affine2>& m, int k) {
        const auto it = m.find(k);
        return (it == m.end() ? none : it->second).rescaled(
            job.motionWidth > 0 ? double(plateImage.width()) / job.motionWidth : 1.0);
    };
    const Affine2 viewToPlate = motionOf(job.plateMotion, g) * motionOf(job.viewMotion, anchor).inverse();
    const CameraOptions view = movedCamera(o.camera, job.viewMotion, anchor, job.motionWidth);
    PlateGains pg;
    if (anchor == f) {
        pg = plateExposure(scene, o, view, plateImage, viewToPlate, f);
    } else {
        const VdbFrame av = loadVdbFrame(anchorPath, o.medium.gridName, "", o.medium.sampler, o.medium.up,
                                         o.medium.colourGridName);
        pg = plateExposure(volumesOf(job, anchor, av, calibration), o, view, framePlate(*plate, g), viewToPlate, anchor);
    }
    out.funnel *= pg.funnel;
    out.volumes *= pg.volumes;
    return out;
}

}  // namespace

BBox3 sequenceFraming(const RenderJob& job, int f, const BBox3& loaded) {
    const RenderOptions& o = job.options;
    // An auto-framed camera frames the sequence's first frame on disk, whichever frames this
    // process renders, so farm chunks and resumed renders share one camera.
    if (!o.camera.autoFrame || job.vdb.find('#') == std::string::npos) return loaded;
    const int anchor = framesOnDisk(job.vdb).first;
    if (anchor == f || !fs::exists(expandFramePattern(job.vdb, anchor))) return loaded;
    return loadVdbFrame(expandFramePattern(job.vdb, anchor), o.medium.gridName, "", o.medium.sampler, o.medium.up)
        .framing;
}

Camera frameCamera(const RenderJob& job, int f, const BBox3& framing) {
    const RenderOptions& o = job.options;
    return Camera(movedCamera(o.camera, job.viewMotion, f, job.motionWidth), o.width, o.height, framing);
}

float densityCalibration(const RenderJob& job, const std::string& vdbPath, double loadedHint) {
    const RenderOptions& o = job.options;
    double hint = loadedHint;
    if (job.vdb.find('#') != std::string::npos) {
        const std::string anchor = expandFramePattern(job.vdb, framesOnDisk(job.vdb).first);
        if (anchor != vdbPath && fs::exists(anchor)) hint = densityScaleHintOf(anchor, o.medium.gridName);
        else if (hint <= 0) hint = densityScaleHintOf(vdbPath, o.medium.gridName);  // a .nvdb's sibling
    } else if (hint <= 0) {
        hint = densityScaleHintOf(vdbPath, o.medium.gridName);
    }
    const float sigma = average(o.medium.sigmaS + o.medium.sigmaA);
    return o.medium.wallOpticalDepth > 0 && hint > 0 && sigma > 0 ? float(o.medium.wallOpticalDepth * hint / (3.0 * sigma))
                                                                  : 1.f;
}

CameraOptions movedCamera(const CameraOptions& base, const Affine2& motion, int motionWidth) {
    CameraOptions c = base;
    if (!motion.isIdentity()) {
        c.imageMotion = motion;
        c.imageMotionWidth = motionWidth;
    }
    return c;
}

namespace {

/// Clip frame g's clean plate (RenderJob::cleanPlate), or empty (and g noted in `missing`) when
/// the job has none or its file is not there.
ImageF cleanPlateOf(const RenderJob& job, int g, const ImageF& plate, std::vector<int>& missing) {
    if (job.cleanPlate.empty()) return {};
    ImageF img = readCleanPlate(job.cleanPlate, g, plate.width(), plate.height());
    if (img.empty()) missing.push_back(g);
    return img;
}

}  // namespace

ImageF readCleanPlate(const std::string& pattern, int clipFrame, int width, int height) {
    if (pattern.empty()) return {};
    const std::string path = expandFramePattern(pattern, clipFrame);
    std::error_code ec;
    if (!fs::exists(path, ec)) return {};
    ImageF img = readPlateExr(path);
    if (img.width() != width || img.height() != height)
        throw InputError(path + ": the clean plate is " + std::to_string(img.width()) + "x" +
                         std::to_string(img.height()) + ", the footage's frame " + std::to_string(clipFrame) + " " +
                         std::to_string(width) + "x" + std::to_string(height) +
                         " (expected the same working size: make the plate again with the scene's settings)");
    return img;
}

ImageF framePlate(Footage& plate, int f) {
    ImageF img = plate.read(std::clamp(f, plate.frameNumbers().front(), plate.frameNumbers().back()));
    for (float& v : img.data()) v = srgbDecode(v);
    return img;
}

std::vector<std::vector<DebrisParticle>> simulateDebris(const RenderJob& job) {
    const RenderOptions& o = job.options;
    o.check();
    std::vector<std::vector<DebrisParticle>> out;
    DebrisState debris;
    for (int f : resolveFrames(job)) {
        const VdbFrame vdb = loadVdbFrame(expandFramePattern(job.vdb, f), o.medium.gridName,
                                          o.debris.count > 0 ? o.medium.velocityGridName : "", o.medium.sampler,
                                          o.medium.up);
        advanceDebris(debris, o, job, vdb, f);
        out.emplace_back();
        if (!debris.system) continue;
        for (size_t i = 0; i < debris.system->particles().size(); ++i)
            if (debris.system->released(i)) out.back().push_back(debris.system->particles()[i]);
    }
    return out;
}

CameraOptions turnedCamera(const Camera& camera, const CameraOptions& options, double degrees, double axisX,
                           double axisZ) {
    const double a = degrees * 3.14159265358979323846 / 180, c = std::cos(a), s = std::sin(a);
    // Counter-clockwise seen from +Y: +X turns toward -Z.
    const auto turn = [&](const Vec3& p) {
        const double x = p.x - axisX, z = p.z - axisZ;
        return Vec3{axisX + c * x + s * z, p.y, axisZ - s * x + c * z};
    };
    const Vec3 eye{camera.eye().x, camera.eye().y, camera.eye().z};
    const Vec3 fwd{camera.forward().x, camera.forward().y, camera.forward().z};
    // Look at the point of the view axis nearest the turning axis, so the view stays on the funnel.
    const double hx = fwd.x, hz = fwd.z, h2 = hx * hx + hz * hz;
    const double t = h2 > 1e-12 ? std::max(1.0, ((axisX - eye.x) * hx + (axisZ - eye.z) * hz) / h2) : 1.0;
    CameraOptions o = options;
    o.autoFrame = false;
    o.imageMotion = Affine2();
    o.imageMotionWidth = 0;
    o.position = turn(eye);
    o.lookAt = turn(eye + fwd * t);
    if (camera.perspective()) {
        o.focalLengthMm = 0;
        o.fovDegrees = 2 * std::atan(0.5 * camera.width() / camera.focalPixels()) * 180 / 3.14159265358979323846;
    }
    return o;
}

TurnedViews renderTurnedViews(const RenderJob& given, int f, const std::vector<double>& turnDegrees) {
    RenderJob job = given;
    RenderOptions& o = job.options;
    o.debris.count = 0;
    o.check();
    const std::string vdbPath = expandFramePattern(job.vdb, f);
    if (!fs::exists(vdbPath)) throw InputError("frame " + std::to_string(f) + ": '" + vdbPath + "' does not exist");
    checkVolumeFrames(job, {f});
    VdbFrame vdb = loadVdbFrame(vdbPath, o.medium.gridName, "", o.medium.sampler, o.medium.up, o.medium.colourGridName);
    TurnedViews out;
    out.framing = vdb.framing;
    const BBox3 framed = sequenceFraming(job, f, vdb.framing);
    const Camera own(o.camera, o.width, o.height, framed);
    const float calibration = densityCalibration(job, vdbPath, vdb.densityScaleHint);
    std::unique_ptr<Footage> plate;
    ImageF plateImage;
    std::unique_ptr<Camera> plateCamera;
    if (!job.plate.empty() && job.plateCamera &&
        ((o.ground.enabled && o.ground.texture == GroundTexture::Plate) || o.medium.matchPlate)) {
        FootageOptions fo;
        fo.workingWidth = job.plateWidth;
        plate = std::make_unique<Footage>(job.plate, fo);
        const int g = plateFrameOf(job, *plate, f);
        plateImage = framePlate(*plate, g);
        plateCamera = std::make_unique<Camera>(movedCamera(*job.plateCamera, job.plateMotion, g, job.motionWidth),
                                               plateImage.width(), plateImage.height(), BBox3{});
    }
    FrameScene scene = volumesOf(job, f, vdb, calibration);
    if (plate) {
        scene.plate = &plateImage;
        scene.plateCamera = plateCamera.get();
    }
    const PlateGains pg = sequenceGains(job, plate.get(), plateImage, f, scene, calibration);
    scene.volumeGain = pg.funnel;
    scene.volumesGain = pg.volumes;
    const double ax = 0.5 * (vdb.framing.min.x + vdb.framing.max.x), az = 0.5 * (vdb.framing.min.z + vdb.framing.max.z);
    DebrisState none;
    for (const double deg : turnDegrees) {
        throwIfInterrupted();
        out.cameras.emplace_back(turnedCamera(own, o.camera, deg, ax, az), o.width, o.height, BBox3{});
        const std::unique_ptr<GeometryScene> geometry = buildGeometry(o, none, out.cameras.back());
        scene.geometry = geometry && !geometry->empty() ? geometry.get() : nullptr;
        out.images.push_back(renderFrame(scene, out.cameras.back(), o, nullptr));
        scene.geometry = nullptr;
    }
    return out;
}

RenderReport renderSequence(const RenderJob& job) {
    const auto start = std::chrono::steady_clock::now();
    const RenderOptions& o = job.options;
    o.check();
    if (job.out.empty()) throw UsageError("no output given (--out)");
    const std::vector<int> frames = resolveFrames(job);
    if (frames.size() > 1 && job.out.find('#') == std::string::npos && !isMoviePath(job.out))
        throw UsageError("rendering " + std::to_string(frames.size()) +
                         " frames needs a '#' pattern in --out (or a movie, --out X.mp4)");
    for (const std::string& f : o.debris.objFiles)
        if (!fs::exists(f)) throw InputError("debris mesh '" + f + "' does not exist");
    // Frame N's EXR (and PNG, and movie frame) is written on a second thread while frame N + 1
    // loads and renders: OpenEXR assembles and writes a file in order, partly serially, and that
    // overlaps the next frame's parallel work. A writer's error is rethrown at the next frame; a
    // failure elsewhere still lets the write in flight finish (its frame is complete) before the
    // error leaves, and leaves no movie. The movie (ffmpeg) starts before the first frame.
    RenderReport report;
    DebrisState debris;
    std::unique_ptr<Camera> camera;
    BBox3 framed;  // what an auto-framed camera frames (the sequence's first frame on disk)
    Progress progress("render", frames.size());
    SequenceWriter writer(sequenceOutputs(job.out, o.aovs, job.movieFps > 0 ? job.movieFps : o.debris.fps), o.width,
                          o.height);
    float calibration = -1, gain = -1, volumesGain = -1;
    std::vector<int> missingClean;  // clip frames with no clean plate on disk
    // The plate: the ground is projected from it (ground.texture plate) and the funnel's light
    // matched to it (medium.match_plate), with footage and its camera.
    std::unique_ptr<Footage> plate;
    std::unique_ptr<Camera> plateCamera;
    const bool plateBackground = o.background == Background::Plate || o.background == Background::Clean;
    if (!job.plate.empty() && job.plateCamera &&
        ((o.ground.enabled && o.ground.texture == GroundTexture::Plate) || o.medium.matchPlate || plateBackground)) {
        FootageOptions fo;
        fo.workingWidth = job.plateWidth;
        plate = std::make_unique<Footage>(job.plate, fo);
    }  // the main volume's density multiplier, from the first frame on disk
    for (int f : frames) {
        throwIfInterrupted();
        const std::string vdbPath = expandFramePattern(job.vdb, f);
        VdbFrame vdb = loadVdbFrame(vdbPath, o.medium.gridName, o.debris.count > 0 ? o.medium.velocityGridName : "",
                                   o.medium.sampler, o.medium.up, o.medium.colourGridName);
        if (!camera) {
            framed = sequenceFraming(job, f, vdb.framing);
            camera = std::make_unique<Camera>(frameCamera(job, f, framed));
        } else if (!job.viewMotion.empty()) {
            // The matched view follows the footage's camera, frame by frame.
            camera = std::make_unique<Camera>(frameCamera(job, f, framed));
        }
        advanceDebris(debris, o, job, vdb, f);
        const std::unique_ptr<GeometryScene> geometry = buildGeometry(o, debris, *camera);
        if (calibration < 0) {
            // The optical calibration of the sequence's first frame on disk, for every frame
            // (chunks and resumed renders agree; a funnel that thickens gets more opaque).
            calibration = densityCalibration(job, vdbPath, vdb.densityScaleHint);
            if (calibration != 1.f)
                logInfo("render: density x " + std::to_string(calibration) + " (the funnel's wall " +
                        std::to_string(o.medium.wallOpticalDepth).substr(0, 4) + " optical depths thick)");
        }
        ImageF plateImage, cleanImage;
        if (plate) {
            const int g = plateFrameOf(job, *plate, f);
            plateImage = framePlate(*plate, g);
            // The plate through the camera that filmed it (its own motion on a handheld clip).
            plateCamera = std::make_unique<Camera>(movedCamera(*job.plateCamera, job.plateMotion, g, job.motionWidth),
                                                   plateImage.width(), plateImage.height(), BBox3{});
            if (o.background != Background::Plate) cleanImage = cleanPlateOf(job, g, plateImage, missingClean);
        }
        FrameScene scene = volumesOf(job, f, vdb, calibration);
        if (plate) {
            // The ground is the footage without its funnel when there is a clean plate, unless
            // the footage itself is the background.
            scene.plate = cleanImage.empty() ? &plateImage : &cleanImage;
            scene.plateCamera = plateCamera.get();
            if (o.background == Background::Plate) scene.background = &plateImage;
            if (o.background == Background::Clean && !cleanImage.empty()) scene.background = &cleanImage;
        }
        if (gain < 0) {
            // The plate-matched exposure, from the sequence's first frame on disk (as the calibration).
            const PlateGains pg = sequenceGains(job, plate.get(), plateImage, f, scene, calibration);
            gain = pg.funnel;
            volumesGain = pg.volumes;
        }
        scene.volumeGain = gain;
        scene.volumesGain = volumesGain;
        scene.geometry = geometry && !geometry->empty() ? geometry.get() : nullptr;
        RenderStats stats;
        auto fb = std::make_unique<Framebuffer>(renderFrame(scene, *camera, o, &stats));
        const double secs = stats.cacheSeconds + stats.renderSeconds;
        report.renderSeconds += secs;
        const FrameMetadata meta{f, o.samples, o.seed, secs, vdbPath, vdb.densityGrid, modeName(o.medium),
                                 vdb.density.empty() ? "" : vdb.density.blocks() ? "blocks" : "nanovdb"};
        char phases[160];
        std::snprintf(phases, sizeof phases, "frame %d: read %.1f ms, prepare %.1f ms, light cache %.1f ms, march %.1f ms",
                      f, vdb.readSeconds * 1e3, vdb.prepareSeconds * 1e3, stats.cacheSeconds * 1e3,
                      stats.renderSeconds * 1e3);
        writer.write(std::move(fb), *camera, meta,
                     [&, meta, note = std::string(phases), cacheSecs = stats.cacheSeconds](double writeSeconds) {
                         char line[64];
                         std::snprintf(line, sizeof line, ", write %.1f ms", writeSeconds * 1e3);
                         logDebug(note + line);
                         char done[160];
                         std::snprintf(done, sizeof done, "frame %d: %.3f s (cache %.3f s)", meta.frame,
                                       meta.renderSeconds, cacheSecs);
                         progress.done(done);
                     });
    }
    writer.finish();
    if (!missingClean.empty() && plate)
        logWarn("render: no clean plate for clip frame" + std::string(missingClean.size() == 1 ? " " : "s ") +
                std::to_string(missingClean.front()) + (missingClean.size() > 1 ? " and " + std::to_string(missingClean.size() - 1) + " more" : "") +
                " (" + expandFramePattern(job.cleanPlate, missingClean.front()) + "): the ground shows the footage" +
                (o.background == Background::Clean ? " and the background the sky" : "") +
                " there (run makes the clean plate with plate.enabled)");
    report.outputs = writer.outputs();
    report.frames = frames.size();
    progress.finish();
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return report;
}

}  // namespace tornado::render
