find_package(benchmark REQUIRED)
# With the command line's allocation policy (huge pages for large blocks, reused), so that the
# figures are the ones a user of the command line gets.
add_executable(imualign_bench bench_calibrate.cpp ${PROJECT_SOURCE_DIR}/tools/large_pages.cpp)
target_link_libraries(imualign_bench PRIVATE imualign_internal benchmark::benchmark)
target_compile_options(imualign_bench PRIVATE ${IMUALIGN_WARNINGS})
