#pragma once
/// \file plate_gain.h
/// The gain medium.match_plate gives a volume's light, declared by its layer (volume_layer.h)
/// and applied by the render (FrameScene::volumeGains).

#include <string>

namespace tornado {

enum class PlateGain {
    Own,     ///< measured where the layers of this kind cover the view alone (the storm deck)
    Funnel,  ///< the funnel's (a volume lit as the funnel is: its dust)
    None,    ///< 1: the volume's light as rendered
};

/// As a layer's VDB file records it (metadata `tornadovdb_plate_gain`): "own", "funnel", "none".
inline const char* plateGainName(PlateGain g) {
    return g == PlateGain::Funnel ? "funnel" : g == PlateGain::None ? "none" : "own";
}
/// The gain a file's `tornadovdb_plate_gain` names; Own for "" (anyone's VDB) or a name unknown.
inline PlateGain plateGainOf(const std::string& name) {
    return name == "funnel" ? PlateGain::Funnel : name == "none" ? PlateGain::None : PlateGain::Own;
}

/// The metadata on a `Cd` grid that says what its colour is: `radiance` (the radiance the matched
/// camera saw, shown unlit: the storm base from the plate); absent, a tint of the light scattered.
inline constexpr const char* kColourRoleMeta = "colour_role";
inline constexpr const char* kColourRoleRadiance = "radiance";

}  // namespace tornado
