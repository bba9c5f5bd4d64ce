cmake_minimum_required(VERSION 3.22)
project(tornadovdb VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TORNADO_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TORNADO_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(TORNADO_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

# -ffp-contract=off keeps floating-point results identical across compilers and flags (pbrt).
add_compile_options(-Wall -Wextra -ffp-contract=off)
if(TORNADO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Debian's OpenImageIO CMake config lists /usr/include/opencv4 in its include path, which only
# exists with OpenCV installed; locate the library directly instead of pulling in OpenCV.
find_path(OIIO_INCLUDE_DIR OpenImageIO/imageio.h REQUIRED)
find_library(OIIO_LIBRARY OpenImageIO REQUIRED)
find_library(OIIO_UTIL_LIBRARY OpenImageIO_Util REQUIRED)
add_library(tornado_oiio INTERFACE)
target_include_directories(tornado_oiio INTERFACE ${OIIO_INCLUDE_DIR})
target_link_libraries(tornado_oiio INTERFACE ${OIIO_LIBRARY} ${OIIO_UTIL_LIBRARY})
find_package(OpenEXR CONFIG REQUIRED)
include(GNUInstallDirs)
find_package(TBB CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
# OpenCV, for the vision in segment/ and track/ only. Debian's per-module -dev packages ship no
# CMake config, so the target is built from the headers and the four libraries.
find_path(OpenCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
foreach(m core imgproc video photo)
  find_library(OpenCV_${m}_LIBRARY opencv_${m} REQUIRED)
endforeach()
add_library(tornado_opencv INTERFACE)
target_include_directories(tornado_opencv SYSTEM INTERFACE ${OpenCV_INCLUDE_DIR})
target_link_libraries(tornado_opencv INTERFACE ${OpenCV_photo_LIBRARY} ${OpenCV_video_LIBRARY}
                      ${OpenCV_imgproc_LIBRARY} ${OpenCV_core_LIBRARY})

# ---- the library: one folder per pipeline stage ---------------------------------------------
add_library(tornado_core STATIC
  src/core/error.cpp
  src/core/log.cpp
  src/core/atomic_file.cpp
  src/core/interrupt.cpp
  src/core/frame_range.cpp
  src/core/image_io.cpp
  src/core/image_module.cpp
  src/core/image.cpp
  src/core/raster.cpp
  src/core/movie_writer.cpp
  src/core/child_process.cpp
  src/core/background_writer.cpp
  src/core/json_fields.cpp
  src/footage/footage.cpp
  src/footage/footage_options.cpp
  src/footage/frame_stream.cpp
  src/synth/synth_clip.cpp
  src/synth/synth_overlay.cpp
  src/synth/synth_options.cpp
  src/segment/segmenter.cpp
  src/segment/segment_options.cpp
  src/segment/overlay.cpp
  src/segment/morphology.cpp
  src/segment/boundary.cpp
  src/segment/segment_output.cpp
  src/track/camera_track.cpp
  src/track/clean_plate.cpp
  src/track/clean_plate_options.cpp
  src/fit/revolute_model.cpp
  src/fit/xor_cost.cpp
  src/fit/nelder_mead.cpp
  src/fit/fitter.cpp
  src/fit/fit_options.cpp
  src/fit/sequence_fitter.cpp
  src/fit/fit_clip.cpp
  src/fit/fit_io.cpp
  src/fit/fit_outputs.cpp
  src/plot/plot.cpp
  src/shape/funnel_shape.cpp
  src/shape/shape_options.cpp
  src/shape/mesh_io.cpp
  src/shape/shape_export.cpp
  src/motion/video_texture.cpp
  src/motion/extend_options.cpp
  src/motion/motion.cpp
  src/look/plate_analysis.cpp
  src/look/plate_colour.cpp
)
add_library(tornado::core ALIAS tornado_core)
target_include_directories(tornado_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tornado_core PUBLIC TBB::tbb nlohmann_json::nlohmann_json Threads::Threads
                      PRIVATE ${CMAKE_DL_LIBS} tornado_opencv)
target_compile_definitions(tornado_core PUBLIC TORNADO_VERSION="${PROJECT_VERSION}")
# Where src/core/image_module.cpp looks for the OpenImageIO module besides the executable's folder.
set_source_files_properties(src/core/image_module.cpp PROPERTIES COMPILE_DEFINITIONS
  "TORNADO_MODULE_BUILD_DIR=\"${CMAKE_BINARY_DIR}\";TORNADO_MODULE_INSTALL_DIR=\"${CMAKE_INSTALL_FULL_LIBDIR}/tornadovdb\"")

# ---- every OpenImageIO (and ffmpeg library) call, in a module loaded on first use ------------
# (see core/image_module.h)
# The footage decoder (src/oiio/movie_decoder.cpp) uses the ffmpeg libraries OpenImageIO links.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libswscale libavutil)
add_library(tornadovdb_oiio MODULE src/oiio/oiio_module.cpp src/oiio/movie_decoder.cpp)
target_include_directories(tornadovdb_oiio PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tornadovdb_oiio PRIVATE tornado_oiio PkgConfig::LIBAV)
set_target_properties(tornadovdb_oiio PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR} PREFIX "lib")
# Anything that reads or writes images needs the module built beside it.
add_dependencies(tornado_core tornadovdb_oiio)

# ---- fields (no OpenVDB) and the VDB cache (the only module that includes OpenVDB) ----------
add_library(tornado_fields STATIC
  src/fields/noise.cpp
  src/fields/wind_model.cpp
  src/fields/funnel_density.cpp
  src/fields/funnel_bake.cpp
  src/fields/density_source.cpp
  src/fields/cloud_deck.cpp
  src/fields/dust_cloud.cpp
  src/fields/volume_layer.cpp
)
add_library(tornado::fields ALIAS tornado_fields)
target_link_libraries(tornado_fields PUBLIC tornado::core)

# Debian ships FindOpenVDB.cmake outside the default module path.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
add_library(tornado_vdb STATIC
  src/vdb/cache_options.cpp
  src/vdb/frame_context.cpp
  src/vdb/vdb_cache.cpp
)
add_library(tornado::vdb ALIAS tornado_vdb)
target_link_libraries(tornado_vdb PUBLIC tornado::fields PRIVATE OpenVDB::openvdb)

# ---- the renderer: Embree only in embree_scene.cpp, OpenVDB/NanoVDB only in volume_grid.cpp ---
find_package(embree 3 CONFIG REQUIRED)
add_library(tornado_render STATIC
  src/render/render_options.cpp
  src/render/camera.cpp
  src/render/brick_dda.cpp
  src/render/volume_grid.cpp
  src/render/shadow_cache.cpp
  src/render/mesh.cpp
  src/render/embree_scene.cpp
  src/render/debris.cpp
  src/render/lit_blocks.cpp
  src/render/integrator.cpp
  src/render/exr_output.cpp
  src/render/render_sequence.cpp
  src/render/sequence_writer.cpp
)
add_library(tornado::render ALIAS tornado_render)
target_link_libraries(tornado_render PUBLIC tornado::core PRIVATE OpenVDB::openvdb embree OpenEXR::OpenEXR
                      OpenEXR::OpenEXRCore)
# Writes the renderer benchmark's test cache (tools/bench/render_vs_vdb_render.sh).
add_executable(make_bench_vdb tools/bench/make_bench_vdb.cpp)
target_link_libraries(make_bench_vdb PRIVATE tornado::fields OpenVDB::openvdb)

# ---- the sprite preview (the paper's renderer) and the preview-vs-render comparison ---------
add_library(tornado_preview STATIC
  src/preview/preview_options.cpp
  src/preview/sprite_atlas.cpp
  src/preview/particle_system.cpp
  src/preview/sprite_renderer.cpp
  src/preview/preview_sequence.cpp
  src/preview/image_metrics.cpp
  src/preview/contact_sheet.cpp
  src/preview/compare.cpp
  src/preview/look_metrics.cpp
)
add_library(tornado::preview ALIAS tornado_preview)
target_link_libraries(tornado_preview PUBLIC tornado::fields tornado::render)
# Writes the preview benchmark's fit.json (tools/bench/preview_vs_render.sh).
add_executable(make_bench_fit tools/bench/make_bench_fit.cpp)
target_link_libraries(make_bench_fit PRIVATE tornado::core)

# ---- the pipeline behind `tornadovdb run`: every stage in order, with resume -----------------
add_library(tornado_pipeline STATIC
  src/scene/scene.cpp
  src/scene/clip_scene.cpp
  src/pipeline/pipeline.cpp
  src/pipeline/run_lock.cpp
  src/pipeline/stage_outputs.cpp
  src/export/shot_export.cpp
)
add_library(tornado::pipeline ALIAS tornado_pipeline)
target_link_libraries(tornado_pipeline PUBLIC tornado::core tornado::vdb tornado::render tornado::preview)
# `export --blender` writes our Blender importer with the shot in it: the script is compiled in,
# so the one copy of it stays tools/blender/render_tornado_vdb.py.
set(TORNADO_BLENDER_PY ${CMAKE_CURRENT_SOURCE_DIR}/tools/blender/render_tornado_vdb.py)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${TORNADO_BLENDER_PY})
file(READ ${TORNADO_BLENDER_PY} TORNADO_BLENDER_PY_TEXT)
file(WRITE ${CMAKE_BINARY_DIR}/generated/blender_script.h.in
  "// Generated from tools/blender/render_tornado_vdb.py by CMake.\n#pragma once\n"
  "static const char* const kBlenderScript = R\"tornadopy(${TORNADO_BLENDER_PY_TEXT})tornadopy\";\n")
configure_file(${CMAKE_BINARY_DIR}/generated/blender_script.h.in ${CMAKE_BINARY_DIR}/generated/blender_script.h COPYONLY)
target_include_directories(tornado_pipeline PRIVATE ${CMAKE_BINARY_DIR}/generated)

# ---- the CLI: one executable, one file per subcommand ----------------------------------------
add_executable(tornadovdb
  tools/tornadovdb/main.cpp
  tools/tornadovdb/cmd_synth.cpp
  tools/tornadovdb/cmd_run.cpp
  tools/tornadovdb/cmd_init.cpp
  tools/tornadovdb/cmd_keys.cpp
  tools/tornadovdb/cmd_plate.cpp
  tools/tornadovdb/cmd_segment.cpp
  tools/tornadovdb/cmd_fit.cpp
  tools/tornadovdb/cmd_shape.cpp
  tools/tornadovdb/cmd_extend.cpp
  tools/tornadovdb/cmd_cache.cpp
  tools/tornadovdb/cmd_render.cpp
  tools/tornadovdb/cmd_preview.cpp
  tools/tornadovdb/cmd_compare.cpp
  tools/tornadovdb/cmd_export.cpp
  tools/tornadovdb/view_flags.cpp
)
target_include_directories(tornadovdb PRIVATE ${CLI11_INCLUDE_DIR} tools/tornadovdb)
target_link_libraries(tornadovdb PRIVATE tornado::pipeline tornado::preview)

if(TORNADO_BUILD_BENCH)
  find_package(benchmark CONFIG REQUIRED)
  add_executable(tornadovdb_bench tools/bench/fit_bench.cpp)
  target_link_libraries(tornadovdb_bench PRIVATE tornado::core benchmark::benchmark)
  # Segmentation per 480x270 frame (the real clip's frames when ../shared/footage is there).
  add_executable(tornadovdb_segment_bench tools/bench/segment_bench.cpp)
  target_link_libraries(tornadovdb_segment_bench PRIVATE tornado::core benchmark::benchmark)
  target_compile_definitions(tornadovdb_segment_bench PRIVATE TORNADO_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")
  # The VDB cache benchmark links OpenVDB, so it is its own program.
  # Compares two analyses (silhouettes and fit.json) frame by frame (tools/bench/fit_vs_ffmpeg.sh).
  add_executable(tornadovdb_fit_compare tools/bench/fit_compare.cpp)
  target_link_libraries(tornadovdb_fit_compare PRIVATE tornado::core)
  # Silhouette against a hand-checked mask: IoU, top and foot rows (tools/bench/segment_eval.sh).
  add_executable(tornadovdb_mask_iou tools/bench/mask_iou.cpp)
  target_link_libraries(tornadovdb_mask_iou PRIVATE tornado::core)
  add_executable(tornadovdb_cache_bench tools/bench/cache_bench.cpp)
  target_link_libraries(tornadovdb_cache_bench PRIVATE tornado::vdb benchmark::benchmark)
  # PlateColour lookups and build, plate analysis and compare's look figures per frame.
  add_executable(tornadovdb_look_bench tools/bench/look_bench.cpp)
  target_link_libraries(tornadovdb_look_bench PRIVATE tornado::preview benchmark::benchmark)
endif()

if(TORNADO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

install(TARGETS tornadovdb RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS tornadovdb_oiio LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/tornadovdb)
