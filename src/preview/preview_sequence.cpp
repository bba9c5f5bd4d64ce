#include "tornado/preview/preview_sequence.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/interrupt.h"
#include "tornado/core/log.h"
#include "tornado/core/movie_writer.h"
#include "tornado/fields/cloud_deck.h"
#include "tornado/fields/density_source.h"
#include "tornado/footage/footage.h"
#include "tornado/look/plate_colour.h"
#include "tornado/render/exr_output.h"
#include "tornado/render/render_sequence.h"
#include "tornado/render/sequence_writer.h"
#include "tornado/shape/shape_export.h"

namespace tornado::preview {
namespace fs = std::filesystem;

namespace {

float srgbToLinear(float v) {
    v = std::clamp(v, 0.f, 1.f);
    return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

double frameTime(const FitSequence& seq, int frame) { return double(frame) / seq.fps; }

}  // namespace

PreviewSequence::PreviewSequence(const PreviewOptions& options, FitSequence seq) : o_(options), seq_(std::move(seq)) {
    o_.check();
    if (seq_.frames.empty()) throw InputError("'" + o_.fitPath + "': the fit has no frames");
    shapeOptions_ = resolvedShapeOptions(seq_, o_.shape);
    for (const FitFrame& f : seq_.frames) {
        FunnelShape shape = FunnelShape::fromFit(f.params, shapeOptions_, shapeOptions_.metersPerPixel, f.frame);
        // The same keyframed motion as the cache, so preview and volume render show one funnel.
        if (!o_.motion.empty()) shape = applyMotion(shape, o_.motion, f.frame);
        shapes_.push_back(std::move(shape));
    }
    const std::string what = o_.fitPath.empty() ? std::string("the fit") : "'" + o_.fitPath + "'";
    frames_ = parseFrameSpec(o_.frames, seq_.frames.back().frame, what, seq_.frames.front().frame);
    for (int f : frames_) indexOf(f);
    const auto atlasStart = std::chrono::steady_clock::now();
    atlas_ = std::make_unique<SpriteAtlas>(o_.sprites);
    logDebug("sprite atlas: " + std::to_string(atlas_->count()) + " puffs of " + std::to_string(atlas_->resolution()) +
             " px in " + std::to_string(std::chrono::duration<double>(std::chrono::steady_clock::now() - atlasStart).count()) + " s");
    // An auto-framed camera frames the sequence's first frame, whichever frames are selected (as
    // `render` frames the first VDB on disk), so farm chunks and resumed previews share one view.
    SourceContext sc;
    sc.density = &o_.density;
    sc.wind = &o_.wind;
    sc.shape = &shapes_.front();
    sc.timeSeconds = frameTime(seq_, seq_.frames.front().frame);
    sc.voxelMeters = o_.voxelSizeMeters;
    framed_ = frameBounds(makeFrameSources(sc));
    camera_ = std::make_unique<render::Camera>(cameraAt(0), o_.width, o_.height, framed_);
    particles_ = std::make_unique<ParticleSystem>(o_.particles, o_.wind, atlas_->count(), shapes_.front(),
                                                  frameTime(seq_, seq_.frames.front().frame));
    renderer_ = std::make_unique<SpriteRenderer>(o_, *atlas_, *camera_);
    if (!o_.colour.footagePath.empty()) {
        FootageOptions fo;
        fo.workingWidth = seq_.imageWidth;
        footage_ = std::make_unique<Footage>(o_.colour.footagePath, fo);
    }
    // The plate is read for what uses it: the ground projected from it, the layers coloured by it.
    const bool plateUsed = (o_.ground.enabled && o_.ground.texture == render::GroundTexture::Plate) ||
                           !enabledLayers(o_.layers).empty();
    if (!o_.plate.footagePath.empty() && o_.plate.camera && plateUsed) {
        FootageOptions fo;
        fo.workingWidth = o_.plate.workingWidth;
        plate_ = std::make_unique<Footage>(o_.plate.footagePath, fo);
        plateIsFootage_ = footage_ && o_.plate.footagePath == o_.colour.footagePath && o_.plate.workingWidth == seq_.imageWidth;
    }
}

PreviewSequence::~PreviewSequence() = default;

render::CameraOptions PreviewSequence::cameraAt(size_t index) const {
    const Affine2& a = seq_.frames[index].viewToReference;
    return o_.followFootageCamera && !a.isIdentity() ? render::movedCamera(o_.camera, a.inverse(), seq_.imageWidth)
                                                         : o_.camera;
}

size_t PreviewSequence::indexOf(int frame) const {
    const auto it = std::lower_bound(seq_.frames.begin(), seq_.frames.end(), frame,
                                     [](const FitFrame& f, int v) { return f.frame < v; });
    if (it == seq_.frames.end() || it->frame != frame)
        throw InputError("frame " + std::to_string(frame) + " is not in the fit '" + o_.fitPath + "' (it has frames " +
                         std::to_string(seq_.frames.front().frame) + "-" + std::to_string(seq_.frames.back().frame) + ")");
    return size_t(it - seq_.frames.begin());
}

const FunnelShape& PreviewSequence::shape(int frame) const { return shapes_[indexOf(frame)]; }

std::unique_ptr<DensitySource> PreviewSequence::layerSource(const VolumeLayer& layer, int frame) const {
    SourceContext sc;
    sc.density = &o_.density;
    sc.layers = &o_.layers;
    sc.wind = &o_.wind;
    sc.shape = &shapes_[indexOf(frame)];
    sc.timeSeconds = frameTime(seq_, frame);
    sc.voxelMeters = o_.voxelSizeMeters;
    sc.tabulate = false;
    // The top of the funnel the footage shows inside the cloud stays uncovered, as in the cache.
    sc.inCloudFraction = inCloudFractionOf(o_.inCloudFraction, frame);
    return makeLayerSource(layer, sc);
}

int PreviewSequence::clipFrameOf(size_t index, const Footage& clip) const {
    return clipFrameFor(seq_.frames[index].frame, clip.frameNumbers(), o_.footageFrames);
}

Affine2 PreviewSequence::footageMotionOf(size_t index) const {
    const int frame = seq_.frames[index].frame;
    if (const auto it = o_.footageFrames.find(frame); it != o_.footageFrames.end()) {
        const auto m = o_.footageMotion.find(it->second);
        return m == o_.footageMotion.end() ? Affine2{} : m->second;
    }
    return seq_.frames[index].viewToReference.inverse();
}

FootageView PreviewSequence::footageView(size_t index, ImageF& linear, const ImageF* plate) {
    FootageView v;
    if (!footage_) return v;
    const FitFrame& f = seq_.frames[index];
    const ImageF img = plate && plateIsFootage_ ? ImageF() : footage_->read(clipFrameOf(index, *footage_));
    if (plate && plateIsFootage_) {
        v.image = plate;
    } else {
        linear = ImageF(img.width(), img.height(), 3);
        for (int y = 0; y < img.height(); ++y)
            for (int x = 0; x < img.width(); ++x)
                for (int c = 0; c < 3; ++c) linear.at(x, y, c) = srgbToLinear(img.at(x, y, std::min(c, img.channels() - 1)));
        v.image = &linear;
    }
    const ImageF& shown = *v.image;
    v.metersPerPixel = shapeOptions_.metersPerPixel;
    v.fitWidth = seq_.imageWidth;
    v.bottomRow = f.params.y;
    v.scaleX = double(shown.width()) / seq_.imageWidth;
    v.scaleY = double(shown.height()) / seq_.imageHeight;
    if (const Affine2 toFrame = footageMotionOf(index); !toFrame.isIdentity()) v.toFrame = toFrame;
    return v;
}

render::Framebuffer PreviewSequence::render(int frame, PreviewStats* stats) {
    render::Framebuffer fb(o_.width, o_.height);
    render(frame, fb, stats);
    return fb;
}

void PreviewSequence::render(int frame, render::Framebuffer& fb, PreviewStats* stats, bool beautyOnly) {
    const size_t target = indexOf(frame);
    if (target < current_)
        throw UsageError("preview frames must be rendered in increasing order (asked for " + std::to_string(frame) +
                         " after " + std::to_string(seq_.frames[current_].frame) + ")");
    // Step through every fit frame in between, each in its own shape's swirl.
    for (; current_ < target; ++current_) {
        const double dt = frameTime(seq_, seq_.frames[current_ + 1].frame) - frameTime(seq_, seq_.frames[current_].frame);
        particles_->advance(shapes_[current_ + 1], dt);
    }
    if (o_.followFootageCamera && (!seq_.frames[target].viewToReference.isIdentity() || moved_)) {
        // The view follows the footage's camera: this frame's camera, its background traced again.
        camera_ = std::make_unique<render::Camera>(cameraAt(target), o_.width, o_.height, framed_);
        renderer_ = std::make_unique<SpriteRenderer>(o_, *atlas_, *camera_);
        moved_ = !seq_.frames[target].viewToReference.isIdentity();
    }
    const int f = seq_.frames[target].frame;
    // The camera motion (the reference view -> the view of the clip frame it shows) on a handheld clip.
    const Affine2 toFrame = footageMotionOf(target);
    // The plate: the clip's frame (an extended frame's source frame; its first or last past its
    // ends), as the render reads it, seen through the camera that filmed it.
    ImageF plate;
    int plateFrame = f;
    if (plate_) {
        plateFrame = clipFrameOf(target, *plate_);
        plate = render::framePlate(*plate_, plateFrame);
        if (!plateCamera_ || !toFrame.isIdentity() || plateMoved_) {
            plateCamera_ = std::make_unique<render::Camera>(
                render::movedCamera(*o_.plate.camera, toFrame, seq_.imageWidth), plate.width(), plate.height(),
                BBox3{});
            plateMoved_ = !toFrame.isIdentity();
        }
    }
    // The clean plate of that frame (the render's ground and the cache's Cd take it where it is).
    const ImageF clean =
        plate_ ? render::readCleanPlate(o_.plate.cleanPattern, plateFrame, plate.width(), plate.height()) : ImageF{};
    const ImageF& cloudPlate = clean.empty() ? plate : clean;
    ImageF linear;
    const FootageView view = footageView(target, linear, plate_ ? &plate : nullptr);
    const std::vector<ParticleInstance> inst = particles_->instances(shapes_[target]);
    // The frame's volume layers: the cache's over this frame's funnel, coloured as the cache
    // colours them (by each layer's rule from the plate, its look colour elsewhere).
    const auto layerStart = std::chrono::steady_clock::now();
    std::vector<std::unique_ptr<DensitySource>> sources;
    std::vector<std::unique_ptr<PlateColour>> colours;
    PreviewBackdrop backdrop;
    for (const VolumeLayer* layer : volumeLayers()) {
        auto source = layerSource(*layer, f);
        if (!source) continue;
        PreviewBackdrop::Layer l;
        l.layer = layer;
        l.source = source.get();
        if (plate_ && o_.shape.projection) {
            const auto it = o_.plate.rows.find(plateFrame);
            const PlateRows rows = it == o_.plate.rows.end() ? PlateRows{} : it->second;
            PlateColourOptions po;
            po.funnel = layer->colourAsFunnel();
            if (!toFrame.isIdentity()) po.toFrame = toFrame;
            colours.push_back(std::make_unique<PlateColour>(cloudPlate, Mask(plate.width(), plate.height(), 1, 0),
                                                            *o_.shape.projection, o_.plate.look, rows.cloudBase,
                                                            rows.ground, plateFrame, po));
            l.field = colours.back().get();
        }
        const Vec3 c = layer->lookColour(o_.plate.look);
        l.colour = render::Vec3f{float(c.x), float(c.y), float(c.z)};
        backdrop.layers.push_back(l);
        sources.push_back(std::move(source));
    }
    if (plate_ && o_.ground.texture == render::GroundTexture::Plate) {
        // As the render's ground: the footage without its funnel unless the footage is the background.
        backdrop.plate = o_.plate.background == render::Background::Plate ? &plate : &cloudPlate;
        backdrop.plateCamera = plateCamera_.get();
    }
    const double layerSetup = std::chrono::duration<double>(std::chrono::steady_clock::now() - layerStart).count();
    renderer_->render(shapes_[target], inst, view, fb, stats, beautyOnly, backdrop);
    if (stats) {
        stats->layerSeconds += layerSetup;
        stats->totalSeconds += layerSetup;
    }
}

PreviewReport runPreview(const PreviewOptions& options) {
    const auto start = std::chrono::steady_clock::now();
    options.check();
    PreviewSequence seq(options, readFitShot(options.fitPath, options.shape.shot));
    const std::vector<int>& frames = seq.frames();
    if (frames.size() > 1 && options.out.find('#') == std::string::npos && !isMoviePath(options.out))
        throw UsageError("previewing " + std::to_string(frames.size()) +
                         " frames needs a '#' pattern in --out (or a movie, --out X.mp4)");
    PreviewReport report;
    if (!enabledLayers(options.layers).empty()) {
        // The funnel the footage shows inside the cloud (run: the cache's fractions) stays uncovered.
        int followed = 0;
        double lo = 1, hi = 0;
        for (int f : frames)
            if (const double v = inCloudFractionOf(options.inCloudFraction, f); v > 0)
                ++followed, lo = std::min(lo, v), hi = std::max(hi, v);
        if (followed > 0) {
            char note[200];
            std::snprintf(note, sizeof note,
                          "preview: the wall cloud leaves the funnel's top %.1f-%.1f %% uncovered on %d of %zu frames "
                          "(followed into the cloud)",
                          100 * lo, 100 * hi, followed, frames.size());
            logInfo(note);
        }
    }
    Progress progress("preview", frames.size());
    // Frame N's files are written while frame N + 1 draws, into the framebuffer frame N - 1 had.
    render::SequenceWriter writer(
        render::sequenceOutputs(options.out, options.aovs, seq.fit().fps > 0 ? seq.fit().fps : 24), options.width,
        options.height);
    const bool beautyOnly = writer.options().framePattern.empty();  // a movie alone
    for (int f : frames) {
        throwIfInterrupted();
        PreviewStats stats;
        std::unique_ptr<render::Framebuffer> fb = writer.framebuffer();
        seq.render(f, *fb, &stats, beautyOnly);
        const render::FrameMetadata meta{
            f, 1, options.particles.seed, stats.totalSeconds, options.fitPath, "sprites", "sprite-preview", "sprites"};
        report.renderSeconds += stats.totalSeconds;
        report.frameSeconds.push_back(stats.totalSeconds);
        char note[200];
        std::snprintf(note, sizeof note,
                      "frame %d: %.4f s (particles %.4f, layers %.4f, sprites and background %.4f), %zu sprites", f,
                      stats.totalSeconds, stats.particleSeconds, stats.layerSeconds, stats.compositeSeconds,
                      stats.particles);
        writer.write(std::move(fb), seq.camera(), meta, [&progress, n = std::string(note)](double writeSeconds) {
            char w[48];
            std::snprintf(w, sizeof w, ", written in %.4f s", writeSeconds);
            progress.done(n + w);
        });
    }
    writer.finish();
    report.outputs = writer.outputs();
    progress.finish();
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return report;
}

}  // namespace tornado::preview
