#pragma once
/// \file preview_sequence.h
/// `tornadovdb preview`: fit.json (+ optional footage) -> sprite-preview EXR frames, written with
/// the renderer's EXR writer and frame naming. The particles are simulated from the fit's first
/// frame, so frame f's image is a pure function of the options, the fit and f (not of --frames).

#include <memory>
#include <string>
#include <vector>

#include "tornado/fit/fit_io.h"
#include "tornado/preview/sprite_renderer.h"

namespace tornado {
class Footage;
}

namespace tornado::preview {

/// The preview of one fitted sequence, rendered frame by frame in increasing order.
class PreviewSequence {
public:
    /// Checks the options (UsageError), builds the atlas, the camera (auto-framed on the first
    /// selected frame's density bounds, as `render` frames the first VDB) and the particles at the
    /// fit's first frame. Opens options.colour.footagePath and options.plate.footagePath when set
    /// (InputError when unreadable; one clip read once a frame when they are the same).
    PreviewSequence(const PreviewOptions& options, FitSequence seq);
    ~PreviewSequence();
    PreviewSequence(const PreviewSequence&) = delete;
    PreviewSequence& operator=(const PreviewSequence&) = delete;

    /// Frames selected by options.frames, ascending (fit frame numbers).
    const std::vector<int>& frames() const { return frames_; }
    /// Advances the particles to `frame` (a fit frame, not earlier than the last one rendered)
    /// and renders it: the enabled volume layers where they lie among the particles (over those
    /// behind them: PreviewBackdrop::layers); with a plate, the ground projected from it.
    /// Throws InputError for a frame not in the fit, UsageError for going back.
    render::Framebuffer render(int frame, PreviewStats* stats = nullptr);
    /// The same into `fb` (the preview's size; SpriteRenderer::render says which layers it writes).
    void render(int frame, render::Framebuffer& fb, PreviewStats* stats = nullptr, bool beautyOnly = false);

    /// The camera of the frame last rendered (of the first before any): with
    /// PreviewOptions::followFootageCamera it follows the footage's camera frame by frame.
    const render::Camera& camera() const { return *camera_; }
    const ParticleSystem& particles() const { return *particles_; }
    const FunnelShape& shape(int frame) const;
    /// Layer `layer`'s source that `frame` draws (the cache's, over its funnel, with its
    /// inCloudFraction); null when the layer is disabled or has none there.
    std::unique_ptr<DensitySource> layerSource(const VolumeLayer& layer, int frame) const;
    double metersPerPixel() const { return shapeOptions_.metersPerPixel; }
    const FitSequence& fit() const { return seq_; }

private:
    size_t indexOf(int frame) const;
    render::CameraOptions cameraAt(size_t index) const;
    /// The frame's footage for the particles' colours: `plate` when the plate is the same clip at
    /// the same size, else read into `linear`.
    FootageView footageView(size_t index, ImageF& linear, const ImageF* plate);
    /// The clip frame fit frame `index` reads its footage from (PreviewOptions::footageFrames),
    /// and that frame's camera motion (the reference view -> its view).
    int clipFrameOf(size_t index, const Footage& clip) const;
    Affine2 footageMotionOf(size_t index) const;
    PreviewOptions o_;
    FitSequence seq_;
    ShapeOptions shapeOptions_;
    std::vector<FunnelShape> shapes_;  // one per fit frame
    std::vector<int> frames_;
    std::unique_ptr<SpriteAtlas> atlas_;
    std::unique_ptr<render::Camera> camera_;
    BBox3 framed_;        // what an auto-framed camera frames (the first frame's bounds)
    bool moved_ = false;  // camera_ is a frame's moved camera
    std::unique_ptr<ParticleSystem> particles_;
    std::unique_ptr<SpriteRenderer> renderer_;
    std::unique_ptr<Footage> footage_;
    std::unique_ptr<Footage> plate_;  // options.plate's clip
    std::unique_ptr<render::Camera> plateCamera_;  // sized to its frames (made with the first)
    bool plateMoved_ = false;  // plateCamera_ is a frame's moved camera
    bool plateIsFootage_ = false;  // the particles' footage is the plate (same clip, same size)
    size_t current_ = 0;  // fit frame index the particles are at
};

/// What runPreview wrote.
struct PreviewReport {
    std::vector<std::string> outputs;  ///< the frames' EXRs in order, then the movie
    double seconds = 0;          ///< wall time of the whole job
    double renderSeconds = 0;    ///< time in SpriteRenderer::render, summed
    std::vector<double> frameSeconds;
};

/// Runs `tornadovdb preview`: validates, reads fit.json, renders every selected frame and writes
/// it (render::SequenceWriter: EXR, optional PNG, and/or the H.264 flipbook, options.out X.mp4
/// or aovs.movie) while the next frame draws, one progress line per frame.
PreviewReport runPreview(const PreviewOptions& options);

}  // namespace tornado::preview
