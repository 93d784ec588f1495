# Analyses of a campaign as a function of its unit cube (issue #29): falsify, estimate,
# sensitivity. Each flies its points through wingman::montecarlo's PointFlyer.
find_package(pagmo REQUIRED)  # Debian libpagmo-dev: CMA-ES (falsify)

add_library(wingman_analysis STATIC
  src/falsify.cpp)
add_library(wingman::analysis ALIAS wingman_analysis)
set_target_properties(wingman_analysis PROPERTIES EXPORT_NAME analysis
                                                  POSITION_INDEPENDENT_CODE ON)
target_include_directories(wingman_analysis PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(wingman_analysis
  PUBLIC wingman::montecarlo
  PRIVATE Pagmo::pagmo nlohmann_json::nlohmann_json
          $<BUILD_INTERFACE:wingman_warnings> $<BUILD_INTERFACE:wingman_fp_policy>)
wingman_link_openmp(wingman_analysis)

install(TARGETS wingman_analysis EXPORT wingmanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/wingman DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
