#pragma once
/// \file scene_stages.h
/// Readers of the scene sections that configure the stages after the fit (extend, shape, motion,
/// density, wind, cache), and their effective JSON. Used by scene.cpp; keys are snake_case.

#include <nlohmann/json.hpp>

#include "tornado/scene/json_fields.h"
#include "tornado/scene/scene.h"

namespace tornado {

void readShapeSection(JsonFields f, ShapeOptions& o);
void readDensitySection(JsonFields f, const nlohmann::json* root, JsonDiagnostics& diag, DensityParams& o);
void readWindSection(JsonFields f, WindModel& o);
void readCacheSection(JsonFields f, CacheOptions& o, bool& enabled);
void readExtendSection(JsonFields f, int& frames, ExtendOptions& o);
/// Reads `root["motion"]` through the motion module's parser; its errors join the diagnostics.
void readMotionSection(const nlohmann::json* root, const std::string& file, JsonDiagnostics& diag, Motion& m);
/// Camera, sun, sky and ground: one view shared by the render and the preview.
struct SceneView {
    render::CameraOptions camera;
    render::SunOptions sun;
    render::SkyOptions sky;
    render::GroundOptions ground;
    bool matchFootage = false;
};
/// Reads the top-level "camera", "sun", "sky" and "ground" objects.
void readViewSections(JsonFields& top, SceneView& view);
void readRenderSection(JsonFields f, render::RenderOptions& o, bool& enabled, std::string& vdb, std::string& frames);
void readPreviewSection(JsonFields f, preview::PreviewOptions& o, bool& enabled, bool& colourFromFootage);
void readCompareSection(JsonFields f, std::string& frames, bool& enabled);
/// Effective view, render, preview and compare sections.
nlohmann::json renderPreviewToJson(const Scene& s);
/// The effective values of those sections, in the same keys.
nlohmann::json stagesToJson(const Scene& s);

}  // namespace tornado
