#pragma once
/// \file render_options.h
/// Everything a render needs besides the VDB frames: camera, lights, ground, debris, sampling and
/// output. Filled by the CLI flags and the scene reader; `validate()` reports every problem at
/// once.

#include <cstdint>
#include <string>
#include <vector>

#include "tornado/core/affine2.h"
#include "tornado/core/option_table.h"
#include "tornado/render/render_math.h"

namespace tornado::render {

/// Camera projection.
enum class Projection { Perspective, Orthographic };

/// Camera. With `autoFrame` the position/look-at are chosen to frame the volume from the front
/// (+Z looking toward -Z), as vdb_render does when given no camera.
struct CameraOptions {
    Projection projection = Projection::Perspective;
    bool autoFrame = true;          ///< ignore position/lookAt and frame the volume's bounds
    Vec3 position{0, 0, 10};        ///< metres
    Vec3 lookAt{0, 0, 0};           ///< metres
    Vec3 up{0, 1, 0};
    double fovDegrees = 40;         ///< horizontal field of view (perspective), as vdb_render -fov
    double focalLengthMm = 0;       ///< > 0 overrides fovDegrees, with filmWidthMm
    double filmWidthMm = 36;        ///< film back width for focalLengthMm
    double orthoWidthMeters = 0;    ///< orthographic frame width (0 = auto from the bounds)
    /// The footage's camera motion, which the matched view follows (not a scene key: `run` sets
    /// it per frame): a map of the image plane from the view as placed (the shot's reference
    /// frame) to this frame's view, the inverse of fit.json's frames[].camera.to_reference, in
    /// the pixels of an image `imageMotionWidth` wide (the fit's working width; 0 = the camera's
    /// own width), applied after the projection. For a pinhole a similarity of the image is
    /// exactly new intrinsics (zoom, roll about the axis, a shifted principal point).
    Affine2 imageMotion;
    int imageMotionWidth = 0;
};

/// The sun: a directional light.
struct SunOptions {
    Vec3 direction{0.3, 0.3, 0};    ///< toward the sun (normalised on use), vdb_render's default
    Vec3f color{1.f, 0.96f, 0.9f};  ///< linear RGB
    float intensity = 3.f;          ///< irradiance scale (W/m^2-like units) on a surface facing the sun
    /// With footage and the matched view (`run`): the direction from the clip (look.json's
    /// sun.side and sun.facing: left/right of the funnel, in front of it or behind it) at
    /// plateElevationDegrees above the horizon; an unknown side or facing keeps `direction`'s.
    bool fromPlate = true;
    /// The sun's elevation when its direction comes from the plate: low, as under a storm's base
    /// (a higher sun is hidden by the deck and lights nothing).
    double plateElevationDegrees = 17;
};

/// Sky: a uniform-radiance dome used as ambient light and as the background.
struct SkyOptions {
    Vec3f zenith{0.25f, 0.32f, 0.42f};   ///< radiance straight up (linear RGB)
    Vec3f horizon{0.55f, 0.58f, 0.62f};  ///< radiance at the horizon (background gradient)
    float ambient = 1.f;                 ///< scale of the sky's ambient light on volume and ground
    bool visible = true;                 ///< draw the sky behind everything (else transparent)
    /// With footage and the matched view (`run`): zenith and horizon from the plate (look.json,
    /// where the clip shows sky), so the render's sky and its ambient light are the clip's.
    bool fromPlate = true;
};

/// Ground texture kinds.
/// Plate: the footage projected onto the ground through the matched camera (VFX camera projection),
/// where a render has footage and a matched view; elsewhere (and outside the plate) Fields.
enum class GroundTexture { Solid, Checker, Fields, Plate };

/// A horizontal ground plane at heightMeters that receives shadows.
struct GroundOptions {
    bool enabled = true;
    double heightMeters = 0;
    GroundTexture texture = GroundTexture::Plate;
    Vec3f color{0.32f, 0.30f, 0.22f};    ///< albedo
    Vec3f color2{0.22f, 0.26f, 0.15f};   ///< second albedo for checker/fields
    double tileMeters = 40;              ///< checker/fields feature size
};

/// Debris particles carried by the wind.
struct DebrisOptions {
    int count = 0;                       ///< particles (0 = no debris)
    std::vector<std::string> objFiles;   ///< extra meshes (OBJ); built-ins are board, shingle, chunk
    double sizeMeters = 1.5;             ///< typical longest dimension
    /// Each piece is drawn at least this many pixels long (its mesh scaled up about its centre
    /// where the camera is far): debris a kilometre away still shows. 0 = as simulated.
    double minPixels = 2;
    double spawnRadiusMeters = 0;        ///< start radius around the ground contact (0 = auto)
    /// Median aerodynamic response time (drag toward the air velocity); a particle settles in
    /// still air at g times its own. Each particle's is this times sqrt(its size / sizeMeters)
    /// times a log-normal spread (dragSpread = sigma of its log): light pieces loft high, heavy
    /// ones skitter along the ground.
    double dragSeconds = 0.3;
    double dragSpread = 0.4;
    double fps = 24;                     ///< frame rate of the sequence
    int substeps = 8;                    ///< integration steps per frame
    double preRollSeconds = 3;           ///< simulated before the first rendered frame, in its wind
    double emitSeconds = 2.5;            ///< particles are released over this time from the pre-roll start
    /// Gusts: each particle feels the air plus a turbulent velocity (an Ornstein-Uhlenbeck process
    /// per particle, time scale gustSeconds) whose standard deviation is this fraction of the
    /// local wind speed. The tornado's corner flow is violently turbulent: gusts are what knock
    /// debris off the ground into the updraft. 0 = none.
    double turbulence = 0.3;
    double gustSeconds = 0.5;
    double friction = 0.6;               ///< Coulomb friction coefficient of debris sliding on the ground
};

/// How the volume is integrated.
enum class VolumeMode {
    March,      ///< jittered ray marching (fast default, slightly biased)
    Reference   ///< unbiased: ratio tracking with per-brick majorants (slow; for references)
};
/// How light transmittance to the sun is found (March mode).
enum class ShadowMode { Cache, Ray };

/// How the renderer reads density: dense 9^3 blocks (fast; Auto picks them unless their block
/// table would exceed 256 MB) or NanoVDB's ReadAccessor on a converted grid.
enum class VolumeSampler { Auto, Blocks, NanoVdb };

/// Which way is up in a VDB file: the renderer's world is Y-up (ground at y = 0). Auto reads the
/// file's `up_axis` metadata (tornadovdb caches write it; `cache --up z` writes "z"), else Y (a
/// .nvdb file has no file metadata). Z-up files are turned (x, y, z) -> (x, z, -y) as they load:
/// grids, bounds and velocities.
enum class VolumeUp { Auto, Y, Z };

/// The participating medium, per metre times density (independent of the voxel size).
struct MediumOptions {
    std::string gridName;                ///< float grid; "" = `density` if present, else the first float grid
    std::string velocityGridName = "vel";
    /// Vec3 colour grid (linear RGB; our caches bake `Cd` from the footage): relative to its mean
    /// over the volume it tints the light the medium scatters (in every mode: the lit march, the
    /// march with shadow rays, the reference mode's tracking); "" = none.
    std::string colourGridName = "Cd";
    Vec3f sigmaS{1.2f, 1.15f, 1.1f};     ///< scattering coefficient (1/m) at density 1
    Vec3f sigmaA{0.25f, 0.28f, 0.32f};   ///< absorption coefficient (1/m) at density 1
    float densityScale = 1.f;
    /// Optical calibration: with a cache that records its `density_scale_hint` (ours), the density
    /// is scaled so that the funnel's wall is this many optical depths thick (mean extinction
    /// over r, g, b) whatever the voxel size or the funnel's size, times densityScale; 0 = the
    /// file's density as it is, times densityScale. Edges then stay translucent and the lit
    /// side shows. The sequence's first frame on disk sets the scale for every frame.
    float wallOpticalDepth = 2.5f;
    /// With the plate seen through the render's own camera (the matched view: RenderJob::plate and
    /// plateCamera the same view), the main volume's scattered light is scaled so that its mean
    /// luminance where the funnel covers the frame (its own alpha > 0.5) is the plate's there:
    /// measured once per sequence on the first frame on disk, rendered at a quarter of the size
    /// with one sample (every chunk of a farm agrees). Clamped to [1/4, 4].
    bool matchPlate = true;
    /// The main volume's scattered light times 2^exposure (stops), after matchPlate.
    float exposure = 0.f;
    float g = 0.35f;                     ///< Henyey-Greenstein asymmetry (dust scatters forward)
    int multiScatterOctaves = 3;         ///< 1 = single scattering; Wrenninge's octave approximation
    float stepVoxels = 0.5f;             ///< primary march step in voxels
    float shadowStepVoxels = 1.5f;       ///< shadow-ray step in voxels (ShadowMode::Ray)
    float cacheVoxels = 1.f;             ///< transmittance-cache cell size in voxels
    float transmittanceCutoff = 1e-3f;   ///< stop marching below this transmittance
    VolumeMode mode = VolumeMode::March;
    ShadowMode shadow = ShadowMode::Cache;
    VolumeSampler sampler = VolumeSampler::Auto;
    VolumeUp up = VolumeUp::Auto;        ///< the VDB files' up axis
};

/// Output layers besides the beauty RGBA.
struct AovOptions {
    bool depth = true;      ///< Z (float, camera-space depth in metres)
    bool layers = true;     ///< volume.*, ground.*, debris.* (half)
    bool png = false;       ///< also write an sRGB PNG of the beauty beside the EXR
    std::string compression = "zip";
    /// zlib level of zip/zips compression: 1 writes fastest for a few percent more bytes, 9
    /// smallest (docs/benchmarks.md); 4 is OpenEXR's default.
    int zipLevel = 4;
    /// Also write the sequence as an H.264 movie of the beauty (sRGB, as the PNGs), beside the
    /// frames: 'R/tornado.####.exr' -> R/tornado.mp4 (core/movie_writer.h; ffmpeg).
    bool movie = false;
    int movieCrf = 18;      ///< the movie's x264 constant rate factor: 0 lossless .. 51; 18 looks lossless
};

/// What the render shows where its rays leave the scene (render.background), seen through the
/// plate's camera (the matched view) on a sky dome: the footage as it is (plate), the footage
/// without its funnel (clean: plate/clean.####.exr), or neither: the procedural sky (sky) or
/// nothing (none: transparent, the beauty's alpha the volume's and the surfaces' cover). Where
/// the plate does not reach (another view, a ray outside its picture) the procedural sky, as
/// for plate and clean when the render has no footage.
enum class Background { Plate, Clean, Sky, None };

/// All render settings.
struct RenderOptions {
    int width = 960, height = 540;
    int samples = 4;                     ///< samples per pixel
    uint64_t seed = 1;
    int tileSize = 16;                   ///< 16 or 32
    double memoryBudgetBytes = 8.0e9;    ///< refuse renders whose buffers exceed this
    CameraOptions camera;
    SunOptions sun;
    SkyOptions sky;
    GroundOptions ground;
    DebrisOptions debris;
    MediumOptions medium;
    AovOptions aovs;
    Background background = Background::Clean;

    /// Every problem found (empty when valid); each names the option, the value and the range.
    std::vector<std::string> validate() const;
    /// Bytes the film, output buffers and transmittance cache will need.
    double estimateBytes() const;
    /// Throws UsageError listing all validate() problems, then ResourceError when estimateBytes()
    /// exceeds memoryBudgetBytes (the message carries the estimate).
    void check() const;
};

/// The one spelling of each enum value (scenes, command line, EXR metadata, messages).
const EnumNames& projectionNames();     ///< perspective, orthographic
const EnumNames& groundTextureNames();  ///< solid, checker, fields
const EnumNames& volumeModeNames();     ///< march, reference
const EnumNames& shadowModeNames();     ///< cache, ray
const EnumNames& volumeSamplerNames();  ///< auto, blocks, nanovdb
const EnumNames& volumeUpNames();       ///< auto, y, z
const EnumNames& backgroundNames();     ///< plate, clean, sky, none

/// The option tables (core/option_table.h): scene keys, ranges, docs and flags, declared once.
/// The view (camera, sun, sky, ground) is shared by the render and the preview.
const OptionTable<CameraOptions>& cameraTable();
const OptionTable<SunOptions>& sunTable();
const OptionTable<SkyOptions>& skyTable();
const OptionTable<GroundOptions>& groundTable();
const OptionTable<MediumOptions>& mediumTable();
const OptionTable<DebrisOptions>& debrisTable();
const OptionTable<AovOptions>& aovTable();
/// The render section: resolution, sampling, medium, debris and output layers (no view).
const OptionTable<RenderOptions>& renderTable();
/// Problems of a view (camera, sun, sky, ground tables and their cross-field checks).
std::vector<std::string> validateView(const CameraOptions& camera, const SunOptions& sun, const SkyOptions& sky,
                                      const GroundOptions& ground);
/// "resolution WxH is outside 1x1 .. 16384x16384 (it would need about N GB)", or "" when valid.
std::string resolutionProblem(int width, int height, double bytes);

/// Parses "WxH"; throws UsageError.
void parseResolution(const std::string& text, int& width, int& height);
}  // namespace tornado::render

namespace tornado {
/// Colours and directions in float: an array of 3 numbers, "r,g,b" as text.
template <>
struct OptionValue<render::Vec3f> {
    static constexpr const char* kType = "X,Y,Z";
    static void read(JsonFields& f, const std::string& key, render::Vec3f& v, const Range& r) {
        Vec3 d = v.toDouble();
        OptionValue<Vec3>::read(f, key, d, r);
        v = render::Vec3f(d);
    }
    static nlohmann::json write(const render::Vec3f& v) { return nlohmann::json::array({v.x, v.y, v.z}); }
    static render::Vec3f parse(const std::string& t, const std::string& flag) {
        return render::Vec3f(OptionValue<Vec3>::parse(t, flag));
    }
    static std::string show(const render::Vec3f& v) { return OptionValue<Vec3>::show(v.toDouble()); }
    static bool number(const render::Vec3f&, double&) { return false; }
};
}  // namespace tornado
