# The command-line tool: `hlbvh build` and `hlbvh validate`.
find_package(CLI11 CONFIG REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_executable(hlbvh_cli
  main.cpp
  build_command.cpp
  validate_command.cpp
  report.cpp
)
set_target_properties(hlbvh_cli PROPERTIES OUTPUT_NAME hlbvh)
target_link_libraries(hlbvh_cli PRIVATE
  hlbvh hlbvh_io CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json)
target_compile_definitions(hlbvh_cli PRIVATE HLBVH_VERSION="${PROJECT_VERSION}")
target_compile_options(hlbvh_cli PRIVATE -Wall -Wextra)
