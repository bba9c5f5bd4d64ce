// The volume-layer registry, the layers' settings and the preview's generic sample of a layer.
#include "tornado/fields/volume_layer.h"

#include <algorithm>
#include <atomic>
#include <cmath>

#include "tornado/look/plate_analysis.h"

namespace tornado {

// ---- the built-in layers: one line each (the layer's own file defines its function) ----------
const VolumeLayer& deckLayer();       // cloud_deck.cpp
const VolumeLayer& dustCloudLayer();  // dust_cloud.cpp

namespace {

std::vector<const VolumeLayer*> builtInLayers() { return {&deckLayer(), &dustCloudLayer()}; }

struct Registry {
    std::vector<std::unique_ptr<VolumeLayer>> added;  // registerVolumeLayer's, owned here
    std::vector<const VolumeLayer*> all;
    std::atomic<bool> read{false};
};
Registry& registry() {
    static Registry r;
    return r;
}

bool validName(const std::string& n) {
    return !n.empty() && std::all_of(n.begin(), n.end(), [](char c) {
        return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    });
}

}  // namespace

const std::vector<const VolumeLayer*>& volumeLayers() {
    static const std::vector<const VolumeLayer*>& layers = [] () -> const std::vector<const VolumeLayer*>& {
        Registry& r = registry();
        std::vector<const VolumeLayer*> all = builtInLayers();
        all.insert(all.end(), r.all.begin(), r.all.end());
        r.all = std::move(all);
        r.read = true;
        return r.all;
    }();
    return layers;
}

const VolumeLayer* findVolumeLayer(const std::string& name) {
    for (const VolumeLayer* l : volumeLayers())
        if (l->name() == name) return l;
    return nullptr;
}

std::vector<const VolumeLayer*> enabledLayers(const LayerSettings& s) {
    std::vector<const VolumeLayer*> out;
    for (const VolumeLayer* l : volumeLayers())
        if (l->enabled(s)) out.push_back(l);
    return out;
}

void validateLayers(const LayerSettings& s, std::vector<std::string>& problems) {
    for (const VolumeLayer* l : volumeLayers()) l->table().validateInto(s, l->name(), problems);
}

void registerVolumeLayer(std::unique_ptr<VolumeLayer> layer) {
    Registry& r = registry();
    const std::string name = layer ? layer->name() : "";
    if (r.read) throw InternalError("volume layer '" + name + "' registered after the registry was read");
    if (!validName(name)) throw InternalError("volume layer name '" + name + "' is not of [a-z0-9_]");
    if (name == kFunnelVolume) throw InternalError("volume layer name '" + name + "' is the funnel's volume");
    for (const VolumeLayer* l : builtInLayers())
        if (l->name() == name) throw InternalError("volume layer '" + name + "' is registered twice");
    for (const VolumeLayer* l : r.all)
        if (l->name() == name) throw InternalError("volume layer '" + name + "' is registered twice");
    r.all.push_back(layer.get());
    r.added.push_back(std::move(layer));
}

// ---- settings ---------------------------------------------------------------------------------

LayerSettings::LayerSettings() {
    for (const VolumeLayer* l : volumeLayers()) slots_[l->name()] = l->defaults();
}

LayerSettings::LayerSettings(const LayerSettings& o) {
    for (const auto& [name, slot] : o.slots_) slots_[name] = slot->clone();
}

LayerSettings& LayerSettings::operator=(const LayerSettings& o) {
    if (this != &o) *this = LayerSettings(o);
    return *this;
}

LayerSlot& LayerSettings::slot(const std::string& name) const {
    const auto it = slots_.find(name);
    if (it == slots_.end()) throw InternalError("no volume layer is called '" + name + "'");
    return *it->second;
}

// ---- the preview's generic sample ---------------------------------------------------------------

LayerHit VolumeLayer::previewHit(const DensitySource& source, const Vec3& o, const Vec3& d, float sigmaT) const {
    LayerHit h;
    const BBox3 b = source.bounds();
    if (b.empty()) return h;
    // The ray's span inside the box (slabs).
    double t0 = 0, t1 = 1e300;
    if (!clipToSlabs(o, d, b.min, b.max, t0, t1) || !(t1 > t0)) return h;
    // Midpoint samples: enough for a preview of a smooth volume, and a fixed count (a pixel's
    // cost does not depend on how far the box reaches).
    constexpr int kSamples = 48;
    const double dt = (t1 - t0) / kSamples;
    double taus[kSamples], tau = 0;
    int first = -1;
    for (int i = 0; i < kSamples; ++i) {
        taus[i] = double(source.density(o + d * (t0 + (i + 0.5) * dt))) * dt;
        if (taus[i] > 0 && first < 0) first = i;
        tau += taus[i];
    }
    if (first < 0) return h;
    h.alpha = float(1.0 - std::exp(-double(sigmaT) * tau));
    h.point = o + d * (t0 + (first + 0.5) * dt);
    h.middle = o + d * halfOpacityAt(taus, kSamples, t0, dt, h.alpha, sigmaT);
    return h;
}

double halfOpacityAt(const double* taus, int n, double t0, double dt, float alpha, float sigmaT) {
    const double half = -std::log(1.0 - 0.5 * double(alpha)) / double(sigmaT);
    double acc = 0;
    for (int i = 0; i < n; ++i) {
        if (taus[i] > 0 && acc + taus[i] >= half) return t0 + (i + std::clamp((half - acc) / taus[i], 0.0, 1.0)) * dt;
        acc += taus[i];
    }
    return t0 + n * dt;
}

Vec3 VolumeLayer::lookColour(const PlateLook& look) const { return look.deck.linear; }

}  // namespace tornado
