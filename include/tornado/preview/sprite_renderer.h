#pragma once
/// \file sprite_renderer.h
/// Draws one preview frame: the renderer's sky and ground (same camera, sun, sky and ground
/// options; the funnel's shadow on the ground by a short march through its shell), then the
/// particles as camera-facing sprites sorted back to front and composited with premultiplied
/// alpha. The camera does not move, so the background is traced and lit once; a frame lights
/// again only the ground that can lie in the funnel's shadow. Screen bins of tileSize pixels are
/// composited in parallel (TBB); every bin draws its particles in the global depth order, so the
/// image is bit-identical for any thread count.

#include <memory>
#include <vector>

#include "tornado/core/image.h"
#include "tornado/fields/colour_field.h"
#include "tornado/fields/volume_layer.h"
#include "tornado/preview/particle_system.h"
#include "tornado/preview/sprite_atlas.h"
#include "tornado/render/camera.h"
#include "tornado/render/renderer.h"

namespace tornado::preview {

/// The footage frame matched to the fit: world point -> fit image pixel (the fit's frontal,
/// orthographic view: x = X / mpp + width / 2, y = bottomRow - Y / mpp), scaled to the image.
struct FootageView {
    const ImageF* image = nullptr;  ///< linear RGB of the frame (null = no footage)
    double metersPerPixel = 1;      ///< the sequence's scale
    double fitWidth = 0;            ///< fit image width (pixels)
    double bottomRow = 0;           ///< the frame's funnel bottom row (FunnelParams::y)
    double scaleX = 1, scaleY = 1;  ///< image pixels per fit pixel
    /// The fit's pixels (the shot's reference frame's, where the stabilised funnel is) -> this
    /// frame's fit pixels: the inverse of its camera's to_reference.
    Affine2 toFrame;
    /// Linear RGB of the footage at world point p (bilinear, clamped to the image).
    render::Vec3f colourAt(const Vec3& p) const;
};

/// What a frame draws besides its particles, the sky and the ground (all optional).
struct PreviewBackdrop {
    /// The volume layers (the render's, the same sources: the storm deck, ...): each sampled by
    /// its layer's previewHit() (VolumeLayer) on a grid of every layerNodePixels()-th pixel
    /// interpolated between (the layers are smooth at that scale), their opacities and colours
    /// composited front to back by where each one's opacity along the ray reaches half its own.
    /// Drawn as one layer at the front-most of those depths: the particles nearer than it over
    /// it, the others under it (the wall cloud around the funnel's top covers the particles
    /// inside it, as in the render); the volume layer holds it, `funnel.A`
    /// (Framebuffer::mainAlpha) the particles as seen, held out by the layers in front of them
    /// (the render's funnel matte).
    struct Layer {
        const VolumeLayer* layer = nullptr;
        const DensitySource* source = nullptr;
        /// Its colour where it is hit (the cache's Cd of the layer, from the plate); null:
        /// `colour` times the hit's shade.
        const ColourField* field = nullptr;
        render::Vec3f colour{0.065f, 0.073f, 0.095f};  ///< linear: its look colour (look.json)
    };
    std::vector<Layer> layers;
    /// ground.texture plate: the frame's plate (linear RGB) and the camera that saw it (sized to
    /// it): the ground shows it as the render's does (render::plateGround: darkened where the
    /// funnel shadows it). Null: the procedural ground.
    const ImageF* plate = nullptr;
    const render::Camera* plateCamera = nullptr;
};

/// Layer samples every this many pixels (the grid the layers are evaluated on: about 120 samples
/// across the image's width, every pixel below 240).
int layerNodePixels(int width);

/// Timings of one preview frame (seconds). The background is drawn with the sprites, in the
/// composite (backgroundSeconds stays 0).
struct PreviewStats {
    double backgroundSeconds = 0, particleSeconds = 0, compositeSeconds = 0;
    double layerSeconds = 0;  ///< the volume layers' (part of totalSeconds)
    double totalSeconds = 0;
    size_t particles = 0;   ///< particles drawn (on screen)
};

/// Renders preview frames for fixed options, atlas and camera.
class SpriteRenderer {
public:
    /// Keeps references to `options`, `atlas` and `camera`, which must outlive it. Traces the
    /// camera's rays once: sky radiance, ground albedo, ground points and depths do not change
    /// from frame to frame (only the funnel's shadow does).
    SpriteRenderer(const PreviewOptions& options, const SpriteAtlas& atlas, const render::Camera& camera);
    ~SpriteRenderer();
    /// One frame of `particles` (on `shape`). Layers as the volume renderer's: beauty, volume (the
    /// sprites, premultiplied, A = their opacity), ground (times the sprites' transmittance),
    /// debris (black), Z (nearest sprite above 0.3 opacity, else the ground).
    render::Framebuffer render(const FunnelShape& shape, const std::vector<ParticleInstance>& particles,
                               const FootageView& footage, PreviewStats* stats = nullptr,
                               const PreviewBackdrop& backdrop = {}) const;
    /// The same into `fb` (of the preview's size): a sequence draws each frame into a framebuffer
    /// it has drawn before (no fresh memory). Every pixel of beauty, volume, ground and Z is
    /// overwritten (with `beautyOnly`, as for a movie alone, only the beauty); the debris layer
    /// is left as it is, zeros in a new Framebuffer and in one this renderer drew.
    /// With volume layers, fb.mainAlpha is sized and filled too.
    void render(const FunnelShape& shape, const std::vector<ParticleInstance>& particles, const FootageView& footage,
                render::Framebuffer& fb, PreviewStats* stats = nullptr, bool beautyOnly = false,
                const PreviewBackdrop& backdrop = {}) const;

private:
    struct Splat;
    struct Backdrop;
    struct Tile;
    void drawSplat(Tile& tile, const Splat& s) const;
    std::vector<Splat> splats(const FunnelShape& shape, const std::vector<ParticleInstance>& particles,
                              const FootageView& footage) const;
    /// The volume layers at every pixel: premultiplied RGBA, depth (+inf where they are not
    /// opaque past 0.5) and where they lie along the ray (the camera depth at which the front
    /// one's opacity reaches half its own; +inf where there is none): the sprites nearer than
    /// that are drawn over them, the others under them. Interpolated from a grid of samples
    /// (every `step` pixels, `nx` a row), whose `at` it keeps (nodeAt).
    struct ScreenLayer {
        std::vector<float> rgba, depth, at, nodeAt;
        int step = 1, nx = 0;
    };
    void drawLayers(const PreviewBackdrop& backdrop, ScreenLayer& layer) const;
    /// Sprites over the layers over the background, per screen bin; the ground in the funnel's
    /// shadow lit again, the plate's ground looked up.
    void composite(render::Framebuffer& fb, const FunnelShape& shape, const std::vector<Splat>& splats,
                   bool beautyOnly, const PreviewBackdrop& backdrop, const ScreenLayer* layers) const;
    const PreviewOptions& o_;
    const SpriteAtlas& atlas_;
    const render::Camera& camera_;
    std::unique_ptr<Backdrop> backdrop_;
};

/// For tests: draw sprites with the portable loop where the CPU has AVX2 too (the two are
/// bit-identical; the AVX2 loop is the default).
void useScalarSprites(bool scalar);

/// The renderer's sky radiance for view direction `dir` (unit): zenith/horizon gradient above,
/// 0.6 horizon below. (A copy of the integrator's private rule until it is shared.)
render::Vec3f skyRadiance(const render::SkyOptions& sky, const render::Vec3f& dir);
/// The renderer's ground albedo at world point p (solid, checker or fields).
render::Vec3f groundAlbedo(const render::GroundOptions& ground, const render::Vec3f& p);

}  // namespace tornado::preview
