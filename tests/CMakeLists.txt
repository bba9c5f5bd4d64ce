find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# Unit and integration tests share one binary per area; labels let CI pick subsets.
set(TORNADO_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "Folder holding footage/ (optional)")

function(tornado_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tornado::core tornado_oiio GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    TORNADO_SHARED_DIR="${TORNADO_SHARED_DIR}"
    TORNADO_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    TORNADOVDB_EXE="$<TARGET_FILE:tornadovdb>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endfunction()

tornado_test(core_test core/frame_range_test.cpp core/atomic_file_test.cpp core/image_io_test.cpp
            core/movie_writer_test.cpp core/child_process_test.cpp
            core/background_writer_test.cpp core/error_test.cpp core/option_table_test.cpp)
tornado_test(footage_test footage/footage_test.cpp)
tornado_test(segment_test segment/segmenter_test.cpp segment/segment_eval_test.cpp segment/synth_preset_test.cpp)
tornado_test(track_test track/camera_track_test.cpp track/clean_plate_test.cpp)
target_link_libraries(track_test PRIVATE tornado::pipeline)
add_dependencies(track_test tornadovdb)
tornado_test(fit_test fit/xor_cost_test.cpp fit/nelder_mead_test.cpp fit/fitter_test.cpp fit/fit_clip_test.cpp fit/shot_test.cpp)
tornado_test(scene_test scene/scene_test.cpp scene/keys_test.cpp)
target_link_libraries(scene_test PRIVATE tornado::pipeline)
tornado_test(shape_test shape/funnel_shape_test.cpp)
# The look from the plate: region colours, sun side, footage-projected colour.
tornado_test(look_test look/plate_analysis_test.cpp look/plate_colour_test.cpp look/plate_synth_test.cpp)
tornado_test(motion_test motion/motion_test.cpp motion/video_texture_test.cpp)
add_dependencies(motion_test tornadovdb)
tornado_test(cli_test cli/cli_test.cpp cli/camera_motion_test.cpp cli/overlay_test.cpp)
target_link_libraries(cli_test PRIVATE OpenVDB::openvdb)
add_dependencies(cli_test tornadovdb)
# The bad-input catalogue: every subcommand fed broken files, bad values, absurd sizes and
# outputs it cannot write (read-only and full tmpfs mounts when allowed, a file-size limit).
tornado_test(bad_input_test cli/bad_input_test.cpp)
# Every example of the --help texts, README.md and docs/*.md, checked with `tornadovdb --check`
# (ctest -R cli.DocExamples).
add_executable(doc_examples_test cli/doc_examples_test.cpp)
target_link_libraries(doc_examples_test PRIVATE GTest::gtest_main)
target_compile_definitions(doc_examples_test PRIVATE
  TORNADO_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  TORNADOVDB_EXE="$<TARGET_FILE:tornadovdb>")
gtest_discover_tests(doc_examples_test TEST_PREFIX cli. DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
add_dependencies(doc_examples_test tornadovdb)
target_link_libraries(bad_input_test PRIVATE OpenVDB::openvdb)
add_dependencies(bad_input_test tornadovdb)
tornado_test(fields_test fields/fields_test.cpp)
# The volume-layer registry, with a layer (haze_layer.cpp) registered in this binary alone.
tornado_test(layer_test layers/volume_layer_test.cpp layers/haze_layer.cpp layers/dust_cloud_test.cpp)
target_link_libraries(layer_test PRIVATE tornado::pipeline OpenVDB::openvdb)
target_link_libraries(fields_test PRIVATE tornado::fields)
tornado_test(vdb_test vdb/vdb_cache_test.cpp)
target_link_libraries(vdb_test PRIVATE tornado::vdb OpenVDB::openvdb)
add_dependencies(vdb_test tornadovdb)
# Renders the cache in Blender (Cycles, CPU); skips when blender is not installed.
# Label "blender": `ctest -L blender` runs it alone, `ctest -LE blender` leaves it out.
add_executable(blender_test vdb/blender_render_test.cpp)
target_link_libraries(blender_test PRIVATE tornado::vdb GTest::gtest_main)
target_compile_definitions(blender_test PRIVATE
  TORNADOVDB_EXE="$<TARGET_FILE:tornadovdb>"
  TORNADO_BLENDER_SCRIPT="${CMAKE_SOURCE_DIR}/tools/blender/render_tornado_vdb.py")
gtest_discover_tests(blender_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS blender)
add_dependencies(blender_test tornadovdb)
# `export`: the shot's camera (.chan, shot.json) against the render's own, and its bad input.
tornado_test(export_test cli/export_test.cpp)
add_dependencies(export_test tornadovdb)
# `export --blender`: the saved .blend rendered in Cycles lays over our matched render (label blender).
add_executable(blender_export_test vdb/blender_export_test.cpp)
target_link_libraries(blender_export_test PRIVATE tornado::core tornado_oiio GTest::gtest_main)
target_compile_definitions(blender_export_test PRIVATE TORNADOVDB_EXE="$<TARGET_FILE:tornadovdb>")
gtest_discover_tests(blender_export_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS blender)
add_dependencies(blender_export_test tornadovdb)
tornado_test(render_test render/camera_test.cpp render/volume_render_test.cpp render/debris_test.cpp render/golden_test.cpp
             render/render_cli_test.cpp)
target_link_libraries(render_test PRIVATE tornado::render OpenVDB::openvdb)
add_dependencies(render_test tornadovdb)
tornado_test(preview_test preview/particle_system_test.cpp preview/sprite_preview_test.cpp
             preview/image_metrics_test.cpp preview/look_metrics_test.cpp preview/compare_cli_test.cpp
             preview/movie_cli_test.cpp)
target_link_libraries(preview_test PRIVATE tornado::preview)
add_dependencies(preview_test tornadovdb)

# ---- the pipeline end to end: kill-anywhere resume, and the SLURM farm ----------------------
tornado_test(pipeline_test pipeline/run_farm_test.cpp)
add_dependencies(pipeline_test tornadovdb)
# tornado_tree_compare: do two `tornadovdb run` output folders hold the same results?
add_executable(tornado_tree_compare pipeline/tree_compare.cpp)
target_link_libraries(tornado_tree_compare PRIVATE tornado_oiio OpenVDB::openvdb nlohmann_json::nlohmann_json)
add_test(NAME pipeline.KillAnywhereThenResumeEqualsUninterrupted
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/kill_resume_test.sh
                 $<TARGET_FILE:tornadovdb> $<TARGET_FILE:tornado_tree_compare>)
# COST: the longest test starts first, so it runs beside the others rather than alone at the end.
set_tests_properties(pipeline.KillAnywhereThenResumeEqualsUninterrupted PROPERTIES TIMEOUT 600 LABELS pipeline COST 10000)
add_test(NAME pipeline.InterruptedCommandsCleanUpAndResume
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/interrupt_test.sh
                 $<TARGET_FILE:tornadovdb> $<TARGET_FILE:tornado_tree_compare>)
set_tests_properties(pipeline.InterruptedCommandsCleanUpAndResume PROPERTIES TIMEOUT 600 LABELS pipeline)
# Starts its own single-node SLURM (slurm-wlm + munge, TORNADO_WITH_SLURM=1 tools/install_deps.sh);
# skipped, with the reason, when they are missing or cannot start. `ctest -L slurm` runs it alone.
add_test(NAME pipeline.SlurmFarmEqualsLocalRun
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/slurm_farm_test.sh
                 $<TARGET_FILE:tornadovdb> $<TARGET_FILE:tornado_tree_compare> ${CMAKE_SOURCE_DIR}/tools/slurm/submit.sh)
set_tests_properties(pipeline.SlurmFarmEqualsLocalRun PROPERTIES TIMEOUT 300 LABELS slurm SKIP_RETURN_CODE 77)
