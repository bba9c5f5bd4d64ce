#pragma once
/// \file cloud_deck.h
/// The storm above the funnel: a flat-bottomed cloud deck at the cloud base, its underside
/// billowed with fBm, and a lowered, rotating wall cloud around the funnel's top that the funnel
/// merges into: the wall cloud reaches below the funnel's top by the funnel's whole top
/// fade, so the funnel's fading density and the wall cloud's rising one overlap with no seam.
///
/// Geometry (world metres, Y up; H = the funnel's top, c and rt its centre and radius there, r the
/// horizontal distance from c):
///   underside b(x, z) = lerp(H - overlap, H + rise, s(r)) + billow(r) fBm2(q) ,
///       s(r) = smoothstep((r - 1.5 rt) / (Rw - 1.5 rt)), Rw = wallRadiusScale rt, overlap = topFade H,
///       billow(r) = billowMeters * smoothstep((r - rt) / rt) (smooth where the funnel enters)
///   top     t(x, z) = H + rise + thickness + billowMeters / 2 fBm2(q')
///   density = deckDensity (1 + n(r)) * ramp((y - b) / e) * ramp((t - y) / e) * detail * sideFade,
///       n(r) = 1 - s(r) (the wall cloud: twice as dense, its underside edge e sharper)
/// q is (x, z) turned about the funnel's axis by the wall cloud's spin (counter-clockwise seen from
/// above with the vortex, fading out beyond 2 Rw), drifted, and evolving with time; detail is a 3-D
/// fBm near the underside. Its own voxel size (metres, coarser than the funnel's) and its own VDB
/// sequence (volume "deck").

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tornado/core/option_table.h"
#include "tornado/core/vec.h"
#include "tornado/fields/density_source.h"
#include "tornado/fields/noise.h"

namespace tornado {

/// The deck's settings (the scene's `deck` section).
struct DeckParams {
    bool enabled = true;
    double voxelSizeMeters = 12;      ///< its grid's voxel (m)
    double widthMeters = 7000;        ///< extent along X (m)
    double depthMeters = 6000;        ///< extent along Z (m)
    double offsetXMeters = 0;         ///< the deck's centre relative to the funnel's top, X (m)
    /// How far the deck reaches behind the funnel's top (m); the rest of its depth is toward the
    /// camera (the matched camera is on +Z). From the camera the deck's base then meets the
    /// funnel's top on the cloud-base row and the sky shows below it, as in footage (a deck that
    /// went on kilometres behind the funnel filled the sky down to near the horizon). depth / 2
    /// centres it on the funnel.
    double behindMeters = 150;
    double riseFraction = 0.1;        ///< the flat base above the funnel's top, fraction of its height
    double thicknessMeters = 120;     ///< base to top (m)
    double billowMeters = 30;         ///< fBm displacement of the underside (m)
    double featureMeters = 420;       ///< the billows' first octave (m)
    FbmParams fbm{4, 2.02, 0.5};
    /// Peak density (unit extinction per metre, as our renderer's medium: optical depth ~5 per
    /// 12 m voxel, ~50 through the deck): a storm's base is dark from below, as in footage; a deck
    /// only a few optical depths thick is lit through and as bright as the sky under it.
    double density = 0.3;
    double edgeMeters = 30;           ///< soft underside and top (m)
    double wallRadiusScale = 4;       ///< wall cloud radius / the funnel's top radius
    double spinRadPerSecond = 0.04;   ///< the wall cloud's angular speed (the vortex's sense)
    double driftMetersPerSecond = 2;  ///< the deck's texture drifts along +X (m/s)
    double evolveMetersPerSecond = 3; ///< how fast the billows change (noise units per second x feature)
    uint64_t seed = 3;
};

/// The `deck` section's keys, ranges and flags.
const OptionTable<DeckParams>& deckTable();

class LayerSettings;
class VolumeLayer;
/// The deck's volume layer (volume_layer.h), and its settings in a LayerSettings.
const VolumeLayer& deckLayer();
DeckParams& deckParams(LayerSettings& s);
const DeckParams& deckParams(const LayerSettings& s);
/// Whether these settings bake a deck, whose lowering then hides the dome of the funnel's top
/// above the fit's top row (the matched view's shapes keep the fit's top: ShapeOptions::keepFitTop).
bool deckHidesFitTop(const LayerSettings& s);

/// Per frame (the fit's numbers), the fraction of the funnel's height at its top that the
/// footage shows inside the cloud band (the segmentation followed it up there: its
/// in_cloud_rows over the fit's height). The deck's wall cloud does not hang over that part
/// (CloudDeck's inCloudFraction). Computed once by the pipeline from the segmentation and given
/// to the cache and the preview alike (CacheOptions and PreviewOptions::inCloudFraction); not a
/// setting.
using InCloudFractions = std::map<int, double>;
/// Frame `frame`'s fraction (0: none).
inline double inCloudFractionOf(const InCloudFractions& fractions, int frame) {
    const auto it = fractions.find(frame);
    return it == fractions.end() ? 0.0 : it->second;
}

/// The view the footage saw the funnel's top through, for the lowering in front of it: the top
/// circle's axis at the height the eye sees on the fit's top row (FunnelShape::topRowPoint), its
/// radius and the camera's eye.
struct TopView {
    Vec3 top;
    double radius = 0;
    Vec3 eye;
};

/// One frame of the deck. Keeps references to nothing: the funnel's top is copied.
class CloudDeck : public DensitySource {
public:
    /// `funnelTop` is the centre of the funnel's top, `topRadius` its radius, `topFade` the
    /// funnel's density fade over its top (fraction of its height), `sign` +1 counter-clockwise.
    /// `inCloudFraction` > 0: the footage shows that top part of the funnel inside the cloud
    /// band, in front of it, so the wall cloud's underside stops at the funnel's top instead of
    /// hanging down over its top fade (which would hide what the footage shows).
    /// `view`: the lowering hangs in front of the top circle (toward the eye) down to the plane
    /// through the eye and the top circle's horizontal diameter across the view: from the eye it
    /// hides what of the funnel is above the fit's top row and nothing below it, as the footage's
    /// wall cloud does (the funnel's top then keeps the fit's width, ShapeOptions::keepFitTop).
    CloudDeck(const DeckParams& params, const Vec3& funnelTop, double topRadius, double topFade, double sign,
              double timeSeconds, double inCloudFraction = 0, const std::optional<TopView>& view = std::nullopt);
    ~CloudDeck() override;

    std::string name() const override { return "deck"; }
    std::string volume() const override { return "deck"; }
    double voxelMeters(double) const override { return p_.voxelSizeMeters; }
    BBox3 bounds() const override { return bounds_; }
    float density(const Vec3& p) const override;
    float maxDensity(const BBox3& box) const override;
    double estimateGridBytes(double voxelMeters, double padMeters) const override;
    /// Underside and top heights tabulated per voxel column once; leaves from each column's range.
    std::unique_ptr<SourceBaker> baker(double voxelMeters, double padMeters) const override;

    /// Height of the underside and the top at (x, z) (m).
    void heights(double x, double z, double& bottom, double& top) const;
    /// density(p) given the heights of p's column (heights(p.x, p.z, ...)).
    float densityAt(const Vec3& p, double bottom, double top) const;
    /// The flat base's height (m): the underside away from the wall cloud, before its billows.
    double baseHeight() const { return base_; }
    const DeckParams& params() const { return p_; }

    /// heights() of the n columns (i, k0 + k) * vs, k < n, of one row: the billows through
    /// Fbm::evalMany (bit-identical to heights() column by column).
    void heightsRow(double vs, int i, int k0, int n, double* bottom, double* top) const;

    /// What density() needs of a voxel column (x, z) besides the height: computed once per column
    /// (column()). Plain data, left uninitialised by default (the bake's table of them is large).
    struct Column {
        double bottom, top;  ///< the underside and the top (m)
        double edge;         ///< the soft edge's width (m; sharper under the wall cloud)
        double peak;         ///< 1, up to 2 under the wall cloud
        double side;         ///< the horizontal edge's fade
    };
    /// The column at (x, z) given its heights (heights(x, z, ...)).
    Column column(double x, double z, double bottom, double top) const;
    /// Whether height y of column c carries the underside's 3-D detail (then densityAt needs it).
    bool needsDetail(double y, const Column& c) const;
    /// The detail's lattice coordinates at p, and its values at n such points (Fbm::evalMany).
    void detailCoords(const Vec3& p, float& x, float& y, float& z) const;
    void detailMany(const float* x, const float* y, const float* z, int n, float* out) const;
    /// density() at height y of column c, `lump` the detail at that point (used when needsDetail).
    float densityAt(double y, const Column& c, float lump) const;

private:
    /// The billows' lattice coordinates at (x, z): underside (ux, uw, uz), top (ox, uw, uz).
    void heightCoords(double x, double z, float& ux, float& ox, float& uw, float& uz) const;
    /// The heights at (x, z) from the billows' values there.
    void heightsFrom(double x, double z, float under, float over, double& bottom, double& top) const;
    /// How much of the lowering in front of the top is at (x, z) (0 to 1; 0 without a view), and
    /// the view plane's height there.
    double lobeAt(double x, double z, double& planeY) const;

    DeckParams p_;
    Vec3 top_;
    double rt_, overlap_, sign_, time_;
    double base_, lowest_, highest_;
    BBox3 bounds_;
    std::unique_ptr<Fbm> under_, over_, detail_;
    std::optional<TopView> view_;
};

}  // namespace tornado
