# Fuzz targets: configure with clang and -DIMUALIGN_BUILD_FUZZ=ON (scripts/fuzz.sh does).
set(IMUALIGN_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1)
foreach(target fuzz_c3d fuzz_csv fuzz_text)
  add_executable(imualign_${target} ${target}.cpp)
  target_link_libraries(imualign_${target} PRIVATE imualign_internal)
  target_compile_options(imualign_${target} PRIVATE ${IMUALIGN_FUZZ_FLAGS})
  target_link_options(imualign_${target} PRIVATE ${IMUALIGN_FUZZ_FLAGS})
endforeach()
