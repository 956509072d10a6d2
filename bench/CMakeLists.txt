find_package(benchmark REQUIRED)
add_executable(imualign_bench bench_calibrate.cpp)
target_link_libraries(imualign_bench PRIVATE imualign_internal benchmark::benchmark)
target_compile_options(imualign_bench PRIVATE ${IMUALIGN_WARNINGS})
