#pragma once
/// \file volume_layer.h
/// The volume layers baked beside the funnel (the storm deck, ...). A layer declares everything
/// about itself in one place — its own file, holding one VolumeLayer, and one line in the list of
/// volumeLayers() (volume_layer.cpp):
/// - its name, which is its scene section, its VDB sequence (<name>.####.vdb), its flags'
///   prefix (--<name>-..., --no-<name>) and its name in messages and summaries;
/// - its settings and their OptionTable (keys, ranges, docs, flags);
/// - the density the cache bakes per frame (a DensitySource);
/// - how the sprite preview finds it along a ray (previewHit);
/// - how its Cd takes the plate, and which plate gain the render gives its light.
/// The scene, the cache, the preview, the render's job and `run`'s summary iterate the registry;
/// none of them names a layer. docs/architecture.md walks through adding one.

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "tornado/core/error.h"
#include "tornado/core/option_table.h"
#include "tornado/core/plate_gain.h"
#include "tornado/core/vec.h"
#include "tornado/fields/density_source.h"

namespace tornado {

struct PlateLook;

/// One layer's settings, type-erased so that CacheOptions and PreviewOptions hold every layer's
/// without naming them.
struct LayerSlot {
    virtual ~LayerSlot() = default;
    virtual std::unique_ptr<LayerSlot> clone() const = 0;
};
template <class P>
struct LayerSlotOf final : LayerSlot {
    P value;
    std::unique_ptr<LayerSlot> clone() const override { return std::make_unique<LayerSlotOf>(*this); }
};

/// Every registered layer's settings, by layer name; a value type (copies are deep). Made with
/// each layer's defaults.
class LayerSettings {
public:
    LayerSettings();
    LayerSettings(const LayerSettings& o);
    LayerSettings& operator=(const LayerSettings& o);
    LayerSettings(LayerSettings&&) noexcept = default;
    LayerSettings& operator=(LayerSettings&&) noexcept = default;

    /// Layer `name`'s settings (its VolumeLayerOf<P>'s P); InternalError for an unknown name or
    /// another type.
    template <class P>
    P& get(const std::string& name) {
        auto* s = dynamic_cast<LayerSlotOf<P>*>(&slot(name));
        if (!s) throw InternalError("volume layer '" + name + "': its settings are of another type");
        return s->value;
    }
    template <class P>
    const P& get(const std::string& name) const {
        return const_cast<LayerSettings*>(this)->get<P>(name);
    }

private:
    LayerSlot& slot(const std::string& name) const;
    std::map<std::string, std::unique_ptr<LayerSlot>> slots_;
};

/// What the sprite preview finds of a layer along one ray (LayerHit::alpha 0: nothing).
struct LayerHit {
    float alpha = 0;      ///< opacity along the ray
    Vec3 point;           ///< where the ray meets it (its colour is looked up there)
    Vec3 middle;          ///< where its opacity along the ray reaches half its own
    double shade = 1;     ///< its look colour's factor when no plate colours it
};

/// Along a ray sampled from t0 in n steps of dt with optical depths `taus` (each spread evenly
/// over its step), the distance at which the opacity reaches half of `alpha` (the samples' own,
/// at extinction `sigmaT`); t0 + n dt when rounding keeps it from getting there.
double halfOpacityAt(const double* taus, int n, double t0, double dt, float alpha, float sigmaT);

class VolumeLayer {
public:
    virtual ~VolumeLayer() = default;
    /// Its scene section, its VDB sequence's prefix and flags' prefix: lower case, [a-z0-9_].
    virtual std::string name() const = 0;
    /// What it is, in a few words ("the storm base above the funnel"): --help and summaries.
    virtual std::string what() const = 0;

    /// A slot with its default settings.
    virtual std::unique_ptr<LayerSlot> defaults() const = 0;
    /// Its keys, acting on its settings inside a LayerSettings (the scene's section name()).
    virtual const OptionTable<LayerSettings>& table() const = 0;
    virtual bool enabled(const LayerSettings& s) const = 0;
    virtual void setEnabled(LayerSettings& s, bool on) const = 0;

    /// The frame's density (ctx.layers holds the settings; ctx.shape is a funnel of at least two
    /// sections): null when the layer has none this frame. Its volume() must be name().
    virtual std::unique_ptr<DensitySource> makeSource(const SourceContext& ctx) const = 0;

    /// The preview's sample of `source` (one of this layer's) along a ray (unit `dir`), with
    /// extinction `sigmaT` per unit density. By default a march through its bounds(); a layer
    /// with a cheaper exact answer (the deck's height field) overrides it.
    virtual LayerHit previewHit(const DensitySource& source, const Vec3& origin, const Vec3& dir, float sigmaT) const;

    /// Its Cd from the plate: false takes the cloud's rule (the plate above the cloud base, the
    /// look's deck colour elsewhere), true the funnel's (the silhouette's colour on its rows).
    virtual bool colourAsFunnel() const { return false; }
    /// Its colour where no plate colours it, from the clip's look (linear RGB).
    virtual Vec3 lookColour(const PlateLook& look) const;
    /// The render's gain on its light under medium.match_plate.
    virtual PlateGain plateGain() const { return PlateGain::Own; }
    /// Its Cd from the plate is the radiance the matched camera saw (cache.plate_radiance): the
    /// render shows it unlit, so the matched view shows the footage's own picture there.
    virtual bool plateRadiance() const { return false; }

    /// Its VDB sequence's file name ("deck.####.vdb", "deck.####.nvdb").
    std::string filePattern(const std::string& ext = "vdb") const { return name() + ".####." + ext; }
};

/// A layer whose settings are a P with `bool enabled` and an OptionTable<P>: everything but the
/// layer's own behaviour.
template <class P>
class VolumeLayerOf : public VolumeLayer {
public:
    using Params = P;
    /// The table of P's keys (its section's, without the section name).
    virtual const OptionTable<P>& paramsTable() const = 0;

    const P& params(const LayerSettings& s) const { return s.get<P>(name()); }
    P& params(LayerSettings& s) const { return s.get<P>(name()); }

    std::unique_ptr<LayerSlot> defaults() const override { return std::make_unique<LayerSlotOf<P>>(); }
    const OptionTable<LayerSettings>& table() const override {
        std::call_once(tableOnce_, [this] {
            table_ = std::make_unique<OptionTable<LayerSettings>>(name());
            table_->merge(std::function<P&(LayerSettings&)>([n = name()](LayerSettings& s) -> P& { return s.get<P>(n); }),
                          paramsTable());
        });
        return *table_;
    }
    bool enabled(const LayerSettings& s) const override { return params(s).enabled; }
    void setEnabled(LayerSettings& s, bool on) const override { params(s).enabled = on; }

private:
    mutable std::once_flag tableOnce_;
    mutable std::unique_ptr<OptionTable<LayerSettings>> table_;
};

/// Every layer, in bake order: the built-in list, then those registerVolumeLayer() added.
const std::vector<const VolumeLayer*>& volumeLayers();
/// The layer called `name`, or null.
const VolumeLayer* findVolumeLayer(const std::string& name);
/// The enabled layers of `s`.
std::vector<const VolumeLayer*> enabledLayers(const LayerSettings& s);
/// Every layer's settings checked against its table, each problem under its section ("deck.density
/// ...").
void validateLayers(const LayerSettings& s, std::vector<std::string>& problems);
/// Adds a layer from outside the built-in list (a test's, a plug-in's). Must run before the
/// registry is first read (at static initialisation); InternalError after, or for a name taken
/// or not of [a-z0-9_].
void registerVolumeLayer(std::unique_ptr<VolumeLayer> layer);

/// Registers a layer at static initialisation: `static LayerRegistration<MyLayer> reg;`.
template <class L>
struct LayerRegistration {
    LayerRegistration() { registerVolumeLayer(std::make_unique<L>()); }
};

}  // namespace tornado
