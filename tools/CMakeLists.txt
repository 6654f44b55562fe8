# The command-line tool: `hlbvh build`, `hlbvh validate` and `hlbvh render`.
find_package(CLI11 CONFIG REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PNG REQUIRED)

# The renderer behind `hlbvh render`, a library so that the tests can call it.
add_library(hlbvh_render STATIC renderer.cpp image.cpp font.cpp)
target_include_directories(hlbvh_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hlbvh_render PUBLIC hlbvh PRIVATE PNG::PNG)
target_compile_options(hlbvh_render PRIVATE -Wall -Wextra)

add_executable(hlbvh_cli
  main.cpp
  build_command.cpp
  validate_command.cpp
  report.cpp
  render_command.cpp
)
set_target_properties(hlbvh_cli PROPERTIES OUTPUT_NAME hlbvh)
target_link_libraries(hlbvh_cli PRIVATE
  hlbvh hlbvh_io hlbvh_render CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json)
target_compile_definitions(hlbvh_cli PRIVATE HLBVH_VERSION="${PROJECT_VERSION}")
target_compile_options(hlbvh_cli PRIVATE -Wall -Wextra)
