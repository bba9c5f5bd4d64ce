find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# Unit and integration tests share one binary per area; labels let CI pick subsets.
set(TORNADO_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "Folder holding footage/ (optional)")

function(tornado_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tornado::core GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    TORNADO_SHARED_DIR="${TORNADO_SHARED_DIR}"
    TORNADO_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    TORNADOVDB_EXE="$<TARGET_FILE:tornadovdb>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endfunction()

tornado_test(core_test core/frame_range_test.cpp core/atomic_file_test.cpp core/image_io_test.cpp)
tornado_test(footage_test footage/footage_test.cpp)
tornado_test(segment_test segment/segmenter_test.cpp)
tornado_test(fit_test fit/xor_cost_test.cpp fit/nelder_mead_test.cpp fit/fitter_test.cpp)
tornado_test(scene_test scene/scene_test.cpp)
tornado_test(cli_test cli/cli_test.cpp)
add_dependencies(cli_test tornadovdb)
