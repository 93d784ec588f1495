find_package(NLopt CONFIG REQUIRED)
find_package(Ceres 2.0 REQUIRED)
find_package(pagmo REQUIRED)  # Debian libpagmo-dev: NSGA-II, CMA-ES, xNES
# Debian ships the C library (NLopt::nlopt, whose nlopt.hpp wraps it) and a C++ build
# (NLopt::nlopt_cxx) under the same package name; either serves.
if(TARGET NLopt::nlopt)
  set(WINGMAN_NLOPT NLopt::nlopt)
else()
  set(WINGMAN_NLOPT NLopt::nlopt_cxx)
endif()

add_library(wingman_tuner STATIC src/job.cpp src/journal.cpp src/racing.cpp src/tuner.cpp)
add_library(wingman::tuner ALIAS wingman_tuner)
set_target_properties(wingman_tuner PROPERTIES EXPORT_NAME tuner POSITION_INDEPENDENT_CODE ON)
target_include_directories(wingman_tuner PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(wingman_tuner
  PUBLIC wingman::montecarlo
  PRIVATE ${WINGMAN_NLOPT} Ceres::ceres Pagmo::pagmo yaml-cpp $<BUILD_INTERFACE:wingman_yaml_reader>
          $<BUILD_INTERFACE:wingman_warnings> $<BUILD_INTERFACE:wingman_fp_policy>)
wingman_link_openmp(wingman_tuner)

install(TARGETS wingman_tuner EXPORT wingmanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/wingman DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
