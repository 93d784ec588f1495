# The analyses of a campaign's unit cube (docs/ANALYSIS.md): only the wingman-analysis helper
# links them, so only it maps OpenTURNS.
find_package(OpenTURNS REQUIRED)

add_library(wingman_analysis STATIC
  src/sensitivity.cpp)
add_library(wingman::analysis ALIAS wingman_analysis)
set_target_properties(wingman_analysis PROPERTIES EXPORT_NAME analysis
                                                  POSITION_INDEPENDENT_CODE ON)
target_include_directories(wingman_analysis PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(wingman_analysis
  PUBLIC wingman::montecarlo nlohmann_json::nlohmann_json
  PRIVATE OT $<BUILD_INTERFACE:wingman_warnings> $<BUILD_INTERFACE:wingman_fp_policy>)
wingman_link_openmp(wingman_analysis)
