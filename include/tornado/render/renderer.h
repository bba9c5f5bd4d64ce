#pragma once
/// \file renderer.h
/// Renders one frame: single-scattering volume (march or unbiased tracking) with a sun and sky,
/// clipped against Embree surfaces (ground, debris) that the volume shadows. TBB over square
/// tiles; every random number is a pure function of (seed, frame, pixel, sample, dimension), so
/// the image is bit-identical for any thread count.

#include <vector>

#include "tornado/core/image.h"
#include "tornado/core/large_buffer.h"
#include "tornado/core/plate_gain.h"
#include "tornado/render/camera.h"
#include "tornado/render/volume_grid.h"
#include "tornado/render/geometry.h"

namespace tornado::render {

/// The rendered layers of one frame, float, row 0 at the top.
struct Framebuffer {
    int width = 0, height = 0;
    using Layer = LargeVector<float>;  ///< zeros without a write pass, huge pages (core/large_buffer.h)
    Layer beauty;   ///< RGBA: volume + surfaces + sky seen through the volume
    Layer volume;   ///< RGBA: in-scattered radiance, A = volume opacity
    Layer ground;   ///< RGB: ground radiance times the volume's transmittance
    Layer debris;   ///< RGB: debris radiance times the volume's transmittance
    Layer depth;    ///< Z: camera depth (m) of the nearest surface or the point where
                                 ///< the volume's opacity passes 0.5; +inf when none
    /// A of the main volume (the funnel) as seen when other volumes (the deck) are rendered with
    /// it: the share of the pixel's light it stops, held out by what lies in front of it (a
    /// funnel inside the wall cloud is hidden; EXR `funnel.A`, the funnel's matte); empty otherwise.
    Layer mainAlpha;
    Framebuffer() = default;
    Framebuffer(int w, int h);
    float* px(Layer& layer, int channels, int x, int y) {
        return layer.data() + (size_t(y) * size_t(width) + size_t(x)) * size_t(channels);
    }
};

/// What a frame contains.
struct FrameScene {
    int frame = 1;
    VolumeGrid density;                  ///< may be empty
    float densityScale = 1;              ///< `density`'s multiplier on top of medium.density_scale (calibration)
    /// The light `density` scatters (the lit march) times this: the plate-matched exposure
    /// (medium.match_plate) and medium.exposure.
    float volumeGain = 1;
    /// The light of the `volumes` whose layer takes its own plate gain (PlateGain::Own) times
    /// this: their plate-matched exposure (medium.match_plate, from the pixels they cover without
    /// the funnel).
    float volumesGain = 1;
    /// Volumes of their own (the storm's deck: its own VDB sequence, a coarser voxel), rendered
    /// with `density` by the lit march: every volume shadows the others (toward the sun and the
    /// sky) and the ground. Along a ray the volumes are composited in the order the ray enters
    /// their boxes (exact where they do not overlap; where they do, as at a wall cloud's join,
    /// the nearer box's part of the overlap comes first).
    std::vector<VolumeGrid> volumes;
    /// Each volume's layer name and plate gain, as its file records them (parallel to `volumes`;
    /// missing: Own).
    std::vector<std::string> volumeNames;
    std::vector<PlateGain> volumeGainKinds;
    /// The gain on volume `vi`'s light: volumesGain, volumeGain (the funnel's) or 1, by its kind.
    float gainOfVolume(size_t vi) const {
        const PlateGain k = vi < volumeGainKinds.size() ? volumeGainKinds[vi] : PlateGain::Own;
        return k == PlateGain::Funnel ? volumeGain : k == PlateGain::None ? 1.f : volumesGain;
    }
    /// Colour (`Cd`) of `density` and of each of `volumes` (parallel; none = untinted).
    std::optional<ColourVolume> colour;
    std::vector<std::optional<ColourVolume>> volumeColours;
    /// Whether volume `vi` shows its colour as its radiance (ColourVolume::isRadiance: unlit, no gain).
    bool radianceOf(size_t vi) const {
        return vi < volumeColours.size() && volumeColours[vi] && volumeColours[vi]->isRadiance();
    }
    const GeometryScene* geometry = nullptr;  ///< may be null (no ground, no debris)
    /// ground.texture plate: the frame's footage (linear RGB) and the camera that saw it (sized
    /// to it); the ground shows the plate, darkened where the funnel shadows it more than the
    /// plate's own lighting (the other volumes' shadows are in the plate already). Null: fields.
    const ImageF* plate = nullptr;
    const Camera* plateCamera = nullptr;
    /// render.background plate or clean: the picture (linear RGB) that rays leaving the scene
    /// see, through plateCamera, projected on a sky dome around it; outside it (or null) the sky.
    const ImageF* background = nullptr;
};

/// Timings of one frame (seconds).
struct RenderStats {
    double cacheSeconds = 0, renderSeconds = 0;
    size_t cacheNodes = 0;
};

/// Renders `scene` through `camera` with `options` (validated by the caller).
Framebuffer renderFrame(const FrameScene& scene, const Camera& camera, const RenderOptions& options,
                        RenderStats* stats = nullptr);

/// ground.texture plate: the plate's (linear) colour where `plateCamera` (sized to `plate`) saw
/// world point p, bilinear; false when p is behind it or outside the plate. The renderer's and the
/// sprite preview's plate ground.
bool plateColourAt(const ImageF& plate, const Camera& plateCamera, const Vec3f& p, Vec3f& colour);
/// The ground a plate shows, lit: the plate is the ground as lit in the footage (`ref`, the light
/// that reaches it there: the other volumes' shadows are in the plate already), so the light
/// `lit` that reaches it in our scene darkens it where it is less (the funnel's shadow), never
/// brightens it: plate * min(lit / ref, 1) per channel.
Vec3f plateGround(const Vec3f& plate, const Vec3f& lit, const Vec3f& ref);

/// Transmittance exp(-integral sigma_t) along `ray` over [t0, t1] (m), by the same march the
/// renderer uses (`reference` = false: midpoint steps of options.medium.stepVoxels) or by
/// ratio tracking averaged over `samples` estimates (`reference` = true). For tests.
Vec3f volumeTransmittance(const VolumeGrid& field, const RenderOptions& options, const Ray& ray,
                          float t0, float t1, bool reference, int samples = 1);

}  // namespace tornado::render
