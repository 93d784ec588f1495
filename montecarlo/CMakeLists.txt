find_package(SQLite3 REQUIRED)
find_package(Boost 1.74 REQUIRED)

add_library(wingman_montecarlo STATIC
  src/campaign.cpp
  src/design.cpp
  src/record.cpp
  src/runner.cpp
  src/stats.cpp
  src/store.cpp)
add_library(wingman::montecarlo ALIAS wingman_montecarlo)
set_target_properties(wingman_montecarlo PROPERTIES EXPORT_NAME montecarlo
                                                    POSITION_INDEPENDENT_CODE ON)
target_include_directories(wingman_montecarlo PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(wingman_montecarlo
  PUBLIC wingman::core
  PRIVATE SQLite::SQLite3 Boost::headers yaml-cpp $<BUILD_INTERFACE:wingman_yaml_reader>
          nlohmann_json::nlohmann_json $<BUILD_INTERFACE:wingman_warnings>
          $<BUILD_INTERFACE:wingman_fp_policy>)
wingman_link_openmp(wingman_montecarlo)
# The MPI runner is a library of its own: only what runs `mc --mpi` (the wingman-mpi program)
# links OpenMPI, so nothing else maps its libraries at start-up (docs/PERFORMANCE.md).
find_package(MPI COMPONENTS CXX)
set(WINGMAN_WITH_MPI "${MPI_CXX_FOUND}" PARENT_SCOPE)  # for the package config and the CLI
if(MPI_CXX_FOUND)
  add_library(wingman_montecarlo_mpi STATIC src/mpi_runner.cpp)
  add_library(wingman::montecarlo_mpi ALIAS wingman_montecarlo_mpi)
  set_target_properties(wingman_montecarlo_mpi PROPERTIES EXPORT_NAME montecarlo_mpi
                                                          POSITION_INDEPENDENT_CODE ON)
  target_link_libraries(wingman_montecarlo_mpi
    PUBLIC wingman::montecarlo MPI::MPI_CXX
    PRIVATE $<BUILD_INTERFACE:wingman_warnings> $<BUILD_INTERFACE:wingman_fp_policy>)
  target_compile_definitions(wingman_montecarlo_mpi PUBLIC WINGMAN_HAVE_MPI=1)
  install(TARGETS wingman_montecarlo_mpi EXPORT wingmanTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  message(STATUS "wingman: MPI mode enabled (${MPI_CXX_LIBRARIES})")
else()
  message(STATUS "wingman: MPI not found; wingman mc --mpi is unavailable")
endif()
target_compile_definitions(wingman_montecarlo PRIVATE
  WINGMAN_VERSION="${PROJECT_VERSION}" WINGMAN_GIT_REVISION="${WINGMAN_GIT_REVISION}")

install(TARGETS wingman_montecarlo EXPORT wingmanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/wingman DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
