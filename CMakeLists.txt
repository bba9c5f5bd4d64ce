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
find_package(TBB CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)

# ---- the library: one folder per pipeline stage ---------------------------------------------
add_library(tornado_core STATIC
  src/core/error.cpp
  src/core/log.cpp
  src/core/atomic_file.cpp
  src/core/frame_range.cpp
  src/core/image_io.cpp
  src/core/image.cpp
  src/core/raster.cpp
  src/footage/footage.cpp
  src/synth/synth_clip.cpp
  src/segment/segmenter.cpp
  src/segment/morphology.cpp
  src/segment/boundary.cpp
  src/segment/segment_output.cpp
  src/fit/revolute_model.cpp
  src/fit/xor_cost.cpp
  src/fit/nelder_mead.cpp
  src/fit/fitter.cpp
  src/fit/fit_io.cpp
  src/plot/plot.cpp
  src/scene/json_fields.cpp
  src/scene/scene.cpp
)
add_library(tornado::core ALIAS tornado_core)
target_include_directories(tornado_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tornado_core PUBLIC tornado_oiio TBB::tbb nlohmann_json::nlohmann_json
                      Threads::Threads)
target_compile_definitions(tornado_core PUBLIC TORNADO_VERSION="${PROJECT_VERSION}")

# ---- the CLI: one executable, one file per subcommand ----------------------------------------
add_executable(tornadovdb
  tools/tornadovdb/main.cpp
  tools/tornadovdb/cmd_synth.cpp
  tools/tornadovdb/cmd_segment.cpp
  tools/tornadovdb/cmd_fit.cpp
)
target_include_directories(tornadovdb PRIVATE ${CLI11_INCLUDE_DIR} tools/tornadovdb)
target_link_libraries(tornadovdb PRIVATE tornado::core)

if(TORNADO_BUILD_BENCH)
  find_package(benchmark CONFIG REQUIRED)
  add_executable(tornadovdb_bench tools/bench/fit_bench.cpp)
  target_link_libraries(tornadovdb_bench PRIVATE tornado::core benchmark::benchmark)
endif()

if(TORNADO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
