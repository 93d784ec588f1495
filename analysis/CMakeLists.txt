# falsify, estimate and sensitivity (#29, docs/ANALYSIS.md): commands built on the unit cube of
# a campaign (montecarlo's design.h). Only the wingman-analysis helper links them, so only it
# maps OpenTURNS and pagmo; the library is not installed (its OpenTURNS dependency would become
# every find_package(wingman) consumer's).
find_package(OpenTURNS REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(pagmo REQUIRED)  # Debian libpagmo-dev: CMA-ES (falsify)

add_library(wingman_analysis STATIC
  src/estimate.cpp
  src/falsify.cpp
  src/sensitivity.cpp)
add_library(wingman::analysis ALIAS wingman_analysis)
set_target_properties(wingman_analysis PROPERTIES EXPORT_NAME analysis
                                                  POSITION_INDEPENDENT_CODE ON)
target_include_directories(wingman_analysis PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(wingman_analysis
  PUBLIC wingman::montecarlo nlohmann_json::nlohmann_json
  PRIVATE OT Pagmo::pagmo Boost::headers $<BUILD_INTERFACE:wingman_warnings>
          $<BUILD_INTERFACE:wingman_fp_policy>)
wingman_link_openmp(wingman_analysis)
