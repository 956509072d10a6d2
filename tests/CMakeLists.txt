find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(imualign_tests
  test_quaternion.cpp
  test_nearest_rotation.cpp
  test_triad.cpp
  test_angular_velocity.cpp
  test_gyro_integration.cpp
  test_linear_fit.cpp
  test_refine.cpp
  test_covariance.cpp
  test_calibrate.cpp
  test_time_offset.cpp
  test_streaming.cpp
  test_robustness.cpp
  test_conventions.cpp
  test_broad.cpp
  test_real_honesty.cpp
  test_never_wrong.cpp
  test_efficiency.cpp
  test_pipeline.cpp
  test_evaluate.cpp
  test_world_frame.cpp
  test_combine.cpp
  # The readers, one file each.
  io/test_csv.cpp
  io/test_c3d.cpp
  io/test_motive_csv.cpp
  io/test_qtm_tsv.cpp
  io/test_xsens_txt.cpp
  io/test_apdm_csv.cpp
  io/test_nexus_csv.cpp
  io/test_broad_hdf5.cpp
)
target_include_directories(imualign_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(imualign_tests PRIVATE imualign_internal GTest::gtest_main nlohmann_json::nlohmann_json ZLIB::ZLIB)
# Real data beside the repository (CI lays shared/ next to the clone); tests skip when absent.
target_compile_definitions(imualign_tests PRIVATE IMUALIGN_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
target_compile_options(imualign_tests PRIVATE ${IMUALIGN_WARNINGS})
gtest_discover_tests(imualign_tests DISCOVERY_TIMEOUT 60)

# The BROAD reader on files written here in every HDF5 storage layout: this test alone links the
# HDF5 library (the others would load its thirty libraries at each start).
add_executable(imualign_hdf5_tests io/test_broad_hdf5_layouts.cpp)
target_include_directories(imualign_hdf5_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(imualign_hdf5_tests SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(imualign_hdf5_tests PRIVATE imualign_internal GTest::gtest_main ${HDF5_C_LIBRARIES})
target_compile_definitions(imualign_hdf5_tests PRIVATE ${HDF5_C_DEFINITIONS})
target_compile_options(imualign_hdf5_tests PRIVATE ${IMUALIGN_WARNINGS})
gtest_discover_tests(imualign_hdf5_tests DISCOVERY_TIMEOUT 60)

# The public API alone (no internal include path): a public header that needs an internal one
# fails this build.
add_executable(imualign_public_api_tests test_public_api.cpp)
target_link_libraries(imualign_public_api_tests PRIVATE imualign::imualign GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(imualign_public_api_tests PRIVATE IMUALIGN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(imualign_public_api_tests PRIVATE ${IMUALIGN_WARNINGS})
gtest_discover_tests(imualign_public_api_tests DISCOVERY_TIMEOUT 60)

add_executable(imualign_cli_tests test_cli.cpp)
target_link_libraries(imualign_cli_tests PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(imualign_cli_tests PRIVATE IMUALIGN_BINARY="$<TARGET_FILE:imualign>"
                                                    IMUALIGN_MADGWICK="$<TARGET_FILE:imualign_madgwick>"
                                                    IMUALIGN_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
                                                    IMUALIGN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(imualign_cli_tests PRIVATE ${IMUALIGN_WARNINGS})
add_dependencies(imualign_cli_tests imualign imualign_madgwick)
gtest_discover_tests(imualign_cli_tests DISCOVERY_TIMEOUT 60)

# The Monte-Carlo study of accuracy and 1-sigma coverage (README, scripts/monte_carlo.sh); a
# reduced run of the scenarios issue 8 named is part of the test command, with --check.
add_executable(imualign_monte_carlo monte_carlo.cpp)
target_link_libraries(imualign_monte_carlo PRIVATE imualign_internal)
target_compile_options(imualign_monte_carlo PRIVATE ${IMUALIGN_WARNINGS})
foreach(case IN ITEMS "realistic;60" "walking_scaled_fixed;20" "coning;20" "periodic;30"
                      "small_planar_inverse;20")
  list(GET case 0 scenario)
  list(GET case 1 runs)
  add_test(NAME MonteCarlo.${scenario} COMMAND imualign_monte_carlo --runs ${runs} --scenario ${scenario} --check)
endforeach()

# Hostile input through the command line (issue 9): a table of cases, each with its exit code,
# the file/row/column its message names, inputs unchanged, under 10 s and 1 GB.
add_executable(imualign_hostile_tests hostile/test_hostile.cpp)
target_link_libraries(imualign_hostile_tests PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(imualign_hostile_tests PRIVATE IMUALIGN_BINARY="$<TARGET_FILE:imualign>"
                                                        IMUALIGN_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
target_compile_options(imualign_hostile_tests PRIVATE ${IMUALIGN_WARNINGS})
add_dependencies(imualign_hostile_tests imualign)
gtest_discover_tests(imualign_hostile_tests DISCOVERY_TIMEOUT 60)

# The Python module (issue 12): pytest through ctest, against the command line's JSON. A test
# skipped for want of ../shared/data prints "SKIPPED", which the test command counts as a skip.
if(TARGET imualign_python)
  add_test(NAME Python.pytest
           COMMAND ${Python_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(Python.pytest PROPERTIES
                       ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;IMUALIGN_CLI=$<TARGET_FILE:imualign>;IMUALIGN_SOURCE=${PROJECT_SOURCE_DIR};IMUALIGN_SHARED_DATA=${PROJECT_SOURCE_DIR}/../shared/data"
                       SKIP_REGULAR_EXPRESSION "[0-9]+ skipped")
endif()
if(TARGET imualign_python)
  add_test(NAME Python.example COMMAND ${Python_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/python/calibrate_and_evaluate.py)
  set_tests_properties(Python.example PROPERTIES ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python"
                       PASS_REGULAR_EXPRESSION "identity \\(BROAD's own alignment\\) +RMSE total 4\\.99[0-9]")
endif()
