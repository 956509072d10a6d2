cmake_minimum_required(VERSION 3.22)
# C is enabled because FindHDF5 (later issues) runs a C test compile.
project(imualign VERSION 0.1.0 LANGUAGES C CXX)

option(IMUALIGN_BUILD_TESTS "Build the GoogleTest suite" ON)
option(IMUALIGN_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(IMUALIGN_WERROR "Treat warnings as errors" OFF)
option(IMUALIGN_BUILD_FUZZ "Build the libFuzzer targets (clang): the library with ASan/UBSan" OFF)
option(IMUALIGN_BUILD_PYTHON "Build the Python module (pybind11, Debian's python3)" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_path(FAST_FLOAT_INCLUDE_DIR fast_float/fast_float.h REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
# The BROAD reader loads the HDF5 library when it first reads a file (src/io/broad_hdf5.cpp), so
# that commands on other files do not load its thirty-odd dependencies: the library's own file.
set(IMUALIGN_HDF5_LIBRARY "")
foreach(lib IN LISTS HDF5_C_LIBRARIES)
  get_filename_component(name "${lib}" NAME)
  if(NOT IMUALIGN_HDF5_LIBRARY AND name MATCHES "^libhdf5(_serial)?\\.so")
    get_filename_component(IMUALIGN_HDF5_LIBRARY "${lib}" REALPATH)
  endif()
endforeach()
if(NOT IMUALIGN_HDF5_LIBRARY)
  message(FATAL_ERROR "HDF5's C library (libhdf5.so) not found among HDF5_C_LIBRARIES: ${HDF5_C_LIBRARIES}")
endif()
message(STATUS "HDF5 C library, loaded when an HDF5 file is read: ${IMUALIGN_HDF5_LIBRARY}")
find_package(Threads REQUIRED)  # the CSV reader parses large files on every core
find_package(ZLIB REQUIRED)  # CRC-32 of the inputs in the result (provenance)

# -Wno-restrict: GCC 12 reports false positives inside libstdc++'s std::string operator+.
set(IMUALIGN_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
                      $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
if(IMUALIGN_WERROR)
  list(APPEND IMUALIGN_WARNINGS -Werror)
endif()

add_library(imualign_lib
  src/quaternion.cpp
  src/series.cpp
  src/errors.cpp
  src/triad.cpp
  src/angular_velocity.cpp
  src/gyro_integration.cpp
  src/linear_fit.cpp
  src/nearest_rotation.cpp
  src/covariance.cpp
  src/refine.cpp
  src/observability.cpp
  src/time_offset.cpp
  src/conventions.cpp
  src/calibrate.cpp
  src/streaming.cpp
  src/evaluate.cpp
  src/world_frame.cpp
  src/accelerometer_fit.cpp
  src/combine.cpp
  src/simulate.cpp
  src/perturb.cpp
  src/report.cpp
  src/evaluation_report.cpp
  src/set_report.cpp
  src/batch.cpp
  src/html_report.cpp
  src/svg_plot.cpp
  src/io/file.cpp
  src/io/csv.cpp
  src/io/broad_hdf5.cpp
  src/io/c3d.cpp
  src/io/info.cpp
  src/io/nexus_csv.cpp
  src/io/motive_csv.cpp
  src/io/qtm_tsv.cpp
  src/io/xsens_txt.cpp
  src/io/apdm_csv.cpp
)
add_library(imualign::imualign ALIAS imualign_lib)
# Position-independent: the Python module links it into a shared object.
set_target_properties(imualign_lib PROPERTIES POSITION_INDEPENDENT_CODE ON)
set_target_properties(imualign_lib PROPERTIES OUTPUT_NAME imualign)
target_include_directories(imualign_lib PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_include_directories(imualign_lib PRIVATE ${FAST_FLOAT_INCLUDE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/src)
# The library's internals (the stages of src/, the vendor readers of src/io, the simulator and the
# JSON report), for the command-line tool, the tests, benchmarks and fuzzers: the public API is
# include/imualign (calibrate.h, series.h, errors.h, quaternion.h, io/load.h, streaming.h, evaluate.h and combine.h).
add_library(imualign_internal INTERFACE)
target_include_directories(imualign_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(imualign_internal INTERFACE imualign_lib)
target_link_libraries(imualign_lib PUBLIC Eigen3::Eigen Threads::Threads PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB
                                           ${CMAKE_DL_LIBS})
# HDF5's headers only: the library itself is opened at run time (see IMUALIGN_HDF5_LIBRARY above).
target_include_directories(imualign_lib SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_options(imualign_lib PRIVATE ${IMUALIGN_WARNINGS})
target_compile_definitions(imualign_lib PRIVATE IMUALIGN_VERSION="${PROJECT_VERSION}"
                                               IMUALIGN_HDF5_LIBRARY="${IMUALIGN_HDF5_LIBRARY}" ${HDF5_C_DEFINITIONS})

add_executable(imualign tools/imualign.cpp tools/large_pages.cpp)
target_link_libraries(imualign PRIVATE imualign_internal CLI11::CLI11)
target_compile_options(imualign PRIVATE ${IMUALIGN_WARNINGS})
# Madgwick's filter over an IMU file, for `evaluate`'s worked example and cross-check (not the library).
add_executable(imualign_madgwick tools/imualign_madgwick.cpp)
set_target_properties(imualign_madgwick PROPERTIES OUTPUT_NAME imualign-madgwick)
target_link_libraries(imualign_madgwick PRIVATE imualign::imualign CLI11::CLI11)
target_compile_options(imualign_madgwick PRIVATE ${IMUALIGN_WARNINGS})

if(IMUALIGN_BUILD_FUZZ)
  # The library instrumented for the fuzzers: coverage for libFuzzer, ASan and UBSan.
  target_compile_options(imualign_lib PRIVATE -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                                              -g -O1)
  target_link_options(imualign_lib PUBLIC -fsanitize=address,undefined)
  add_subdirectory(fuzz)
endif()
if(IMUALIGN_BUILD_PYTHON AND NOT IMUALIGN_BUILD_FUZZ)
  # Debian's interpreter, whose python3-numpy and pybind11-dev the set-up installs (a pyenv or
  # virtualenv python3 earlier on PATH may lack them); -DPython_EXECUTABLE=... overrides.
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 CONFIG REQUIRED)
  add_subdirectory(python)
endif()
if(IMUALIGN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(IMUALIGN_BUILD_BENCH)
  add_subdirectory(bench)
endif()
