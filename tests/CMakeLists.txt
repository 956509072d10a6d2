find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(imualign_monte_carlo monte_carlo.cpp)
target_link_libraries(imualign_monte_carlo PRIVATE imualign::imualign)
