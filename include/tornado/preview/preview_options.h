#pragma once
/// \file preview_options.h
/// Settings of the sprite preview (the paper's own renderer): particles on the funnel's surface
/// layers, fBm puff sprites, colour from the footage. One plain struct a scene parser can fill;
/// validate() reports every bad value at once. Camera, sun, sky and ground are the volume
/// renderer's own option structs, so a preview and a render of the same scene share them.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "tornado/core/affine2.h"
#include "tornado/fields/cloud_deck.h"
#include "tornado/fields/volume_layer.h"
#include "tornado/fields/funnel_density.h"
#include "tornado/fields/wind_model.h"
#include "tornado/look/plate_analysis.h"
#include "tornado/look/plate_colour.h"
#include "tornado/motion/motion.h"
#include "tornado/render/render_options.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado::preview {

/// What a particle layer covers.
enum class LayerKind {
    Shell,  ///< the funnel's wall: radius rf (1 + offsetRadii) at every height
    Skirt   ///< the dust skirt at the ground, as the density field's: a squat cone of radius
            ///< skirtRadiusScale rf(bottom) (1 - 0.4 s) over the lowest skirtHeightFraction of the
            ///< funnel (s = 0..1 up the skirt), opacity weighted by (1 - s)^2
};

/// One particle layer (rf = the funnel radius at the particle's height).
struct ParticleLayer {
    LayerKind kind = LayerKind::Shell;
    double offsetRadii = -0.1;  ///< surface offset from the funnel wall, fraction of rf (+ outward)
    int count = 4000;           ///< particles on this layer (>= 0)
    double opacity = 0.8;       ///< peak sprite opacity in (0, 1]
    double sizeRadii = 0.4;     ///< sprite diameter as a fraction of the layer's radius (> 0)
    double skirtRadiusScale = 1.8;     ///< Skirt: cone radius at the ground / rf(bottom) (> 0)
    double skirtHeightFraction = 0.1;  ///< Skirt: cone height / funnel height, in (0, 1]
};

/// The particle system (all times in seconds, lengths in metres unless named otherwise).
struct ParticleOptions {
    std::vector<ParticleLayer> layers = defaultLayers();
    double riseMetersPerSecond = 8;   ///< upward speed along the surface (u); respawn at the base at the top
    double swirlScale = 1;            ///< multiplier on the wind's angular speed (>= 0)
    double spinUpSeconds = 0.75;      ///< time constant of the acceleration along v toward the swirl (> 0)
    double radialJitterRadii = 0.03;  ///< +- random radial offset from the layer surface, fraction of rf (>= 0)
    double minSpriteMeters = 4;       ///< lower bound of a sprite's diameter (> 0)
    double scaleWobble = 0.25;        ///< relative amplitude of the sprite size's variation in time, [0, 1)
    double spinRadiansPerSecond = 0.6;///< maximum sprite rotation rate (either sense)
    uint64_t seed = 1;

    /// Layers matching DensityParams' defaults: the wall, a wispy outer sheath and the dust skirt.
    static std::vector<ParticleLayer> defaultLayers();
};

/// The sprite atlas: a few fBm hypertexture puffs ray-marched once.
struct SpriteOptions {
    int count = 8;              ///< distinct sprites (1..64)
    int resolution = 64;        ///< pixels per sprite side (8..512)
    FbmParams fbm{4, 2.02, 0.5};///< puff noise
    double displacement = 0.45; ///< fBm displacement of the puff's soft sphere, fraction of its radius
    double featureRadii = 0.6;  ///< first-octave feature size, fraction of the puff radius (> 0)
    double density = 6;         ///< extinction at the puff centre, per puff radius (> 0)
    uint64_t seed = 7;
};

/// How particles are coloured.
struct ColourOptions {
    std::string footagePath;                  ///< clip to sample ("" = constant colour)
    render::Vec3f albedo{0.78f, 0.76f, 0.72f};///< dust albedo used with lighting when there is no footage
    double footageGain = 1;                   ///< multiplier on footage texels (linear), > 0
    double wrap = 0.6;                        ///< wrap-lighting softness of the sun's cosine on the layer normal, [0, 1]
    double g = 0.35;                          ///< Henyey-Greenstein asymmetry of the dust (as the renderer's medium)
    double multiScatter = 2;                  ///< multiplier on single scattering for the light scattered more than once (>= 1)
    double ambientOcclusion = 0.4;            ///< fraction of the sky's light reaching the dust (the funnel shades itself), [0, 1]
};

/// The preview's output defaults: the renderer's layers, RLE-compressed. RLE is lossless and
/// far cheaper than zlib on preview frames, whose writes are most of a preview's time; the
/// files are larger (docs/benchmarks.md). `compression` and `zip_level` choose otherwise.
inline render::AovOptions previewAovDefaults() {
    render::AovOptions a;
    a.compression = "rle";
    return a;
}

/// The footage as the plate the matched camera saw (set by `run` with the matched view, as the
/// render's RenderJob::plate; not scene keys): the ground projected from it (ground.texture
/// plate) and the volume layers coloured from it (the cache's Cd rule for each layer, PlateColour).
struct PlateInput {
    std::string footagePath;  ///< the clip ("" = none: the procedural ground, the look's deck colour)
    int workingWidth = 480;   ///< the plate's working width (the fit's image width)
    std::optional<render::CameraOptions> camera;  ///< the camera that saw it (the matched camera)
    PlateLook look = defaultPlateLook();  ///< the clip's colours (segment/look.json): the deck's
    std::map<int, PlateRows> rows;        ///< per clip frame: the segmentation's cloud-base and ground rows
    /// The clean plate (plate/clean.####.exr by clip frame, as RenderJob::cleanPlate; "" = none):
    /// where a frame has one, the layers are coloured from it (as the cache's Cd) and the ground
    /// shows it unless `background` is plate (the render's rule).
    std::string cleanPattern;
    render::Background background = render::Background::Clean;  ///< render.background
};

/// The whole `tornadovdb preview` request.
struct PreviewOptions {
    std::string fitPath;                  ///< fit.json (required)
    std::string out;                      ///< EXR path or '#' pattern ("preview/tornado.####.exr")
    std::string frames = "all";           ///< frame spec in the fit's frame numbers
    int width = 960, height = 540;        ///< pixels
    int tileSize = 32;                    ///< compositing bin size in pixels (8..256)
    render::CameraOptions camera;         ///< as the renderer (auto-framed on the first frame's bounds)
    render::SunOptions sun;
    render::SkyOptions sky;
    render::GroundOptions ground;
    /// depth/layers/png/movie as the renderer writes them; compressed with RLE (previewAovDefaults)
    render::AovOptions aovs = previewAovDefaults();
    ShapeOptions shape;                   ///< pixels -> metres (as `cache`)
    Motion motion;                        ///< rigid path + spine control, applied as `cache` does
    DensityParams density;                ///< as `cache`: its bounds auto-frame the camera like the VDB's would
    /// The volume layers (the storm base, ...): the cache's sections (the same layers the render
    /// shows), drawn where they lie along each ray, over the particles behind them
    /// (PreviewBackdrop::layers); a layer disabled draws nothing.
    LayerSettings layers;
    /// The top part of each frame's funnel the footage shows inside the cloud band, which no
    /// layer's cloud hangs over: the cache's (InCloudFractions). Set by `run`; not a
    /// setting.
    InCloudFractions inCloudFraction;
    PlateInput plate;
    double voxelSizeMeters = 1;           ///< the cache's density voxel (m): the funnel's bounds at it are framed
    WindModel wind;                       ///< swirl direction and angular speed
    ParticleOptions particles;
    SpriteOptions sprites;
    ColourOptions colour;
    double memoryBudgetBytes = 8.0e9;     ///< refuse previews whose buffers exceed this (as `render`)
    /// The matched view follows the footage's camera (not a scene key: `run` sets it with
    /// camera.match_footage): frame f is drawn through `camera` moved by the inverse of its
    /// FitFrame::viewToReference, the footage colours read from frame f through it.
    bool followFootageCamera = false;
    /// The clip frame each output frame's footage colours and plate are read from (an extended
    /// sequence's frames[].extend.source_frame, set by `run` as the render's plateFrames; not
    /// listed: the frame itself, the clip's nearest past its ends: clipFrameFor), and the camera
    /// motion of those clip frames (reference view -> theirs; not listed: none). Not settings.
    std::map<int, int> footageFrames;
    std::map<int, Affine2> footageMotion;

    /// Every problem found (empty when valid), each naming the option, the value and the range.
    std::vector<std::string> validate() const;
    /// Bytes the film, the output copy, the per-pixel background, the sprite atlas and the
    /// particles will need (an upper estimate).
    double estimateBytes() const;
    /// Throws UsageError listing every validate() problem, then ResourceError when
    /// estimateBytes() exceeds memoryBudgetBytes (the message carries the estimate).
    void check() const;
};

/// The `preview` section's keys, ranges and flags (its view is the render's camera, sun, sky and
/// ground tables; its shape, density and wind the cache's).
const OptionTable<PreviewOptions>& previewTable();
const OptionTable<ColourOptions>& colourTable();

}  // namespace tornado::preview
