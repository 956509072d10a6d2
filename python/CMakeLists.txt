# The Python module `imualign` (pybind11), built into build/python/ next to its stubs.
pybind11_add_module(imualign_python MODULE imualign_module.cpp)
set_target_properties(imualign_python PROPERTIES OUTPUT_NAME imualign LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_link_libraries(imualign_python PRIVATE imualign_internal nlohmann_json::nlohmann_json)
target_compile_options(imualign_python PRIVATE ${IMUALIGN_WARNINGS})
add_custom_command(TARGET imualign_python POST_BUILD
                   COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/imualign.pyi
                           ${CMAKE_BINARY_DIR}/python/imualign.pyi)
