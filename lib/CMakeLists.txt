# SLICOT with the reference LAPACK and BLAS, one object whose only global symbol is sb02md_
# (why: the top-level CMakeLists.txt, at WINGMAN_LQR_LIBRARIES).
set(WINGMAN_LQR_OBJECT ${CMAKE_CURRENT_BINARY_DIR}/wingman_lqr_slicot.o)
add_custom_command(
  OUTPUT ${WINGMAN_LQR_OBJECT}
  COMMAND ${CMAKE_CXX_COMPILER} -r -nostdlib -Wl,-u,sb02md_ -o ${WINGMAN_LQR_OBJECT}.all
          ${SLICOT_STATIC_LIBRARY} ${REFERENCE_LAPACK} ${REFERENCE_BLAS}
  COMMAND ${CMAKE_OBJCOPY} --keep-global-symbol=sb02md_ ${WINGMAN_LQR_OBJECT}.all
          ${WINGMAN_LQR_OBJECT}
  DEPENDS ${SLICOT_STATIC_LIBRARY} ${REFERENCE_LAPACK} ${REFERENCE_BLAS}
  COMMENT "SLICOT with its LAPACK and BLAS bound inside one object"
  VERBATIM)

# The YAML reader the config loaders share (wingman/detail/yaml_reader.h): internal, not
# installed, as yaml-cpp is a private dependency of every library that reads YAML.
add_library(wingman_yaml_reader INTERFACE)
target_include_directories(wingman_yaml_reader INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/internal)

add_library(wingman_core STATIC
  # The model: the airframe, its LQR inner loops and autopilots, handling.
  src/model/airframe.cpp
  src/model/control.cpp
  src/model/handling.cpp
  src/model/linalg.cpp
  # The guidance: the leader's pilot, the PID and APF formation laws, predictive avoidance.
  src/guidance/apf.cpp
  src/guidance/avoidance.cpp
  src/guidance/formation.cpp
  src/guidance/leader.cpp
  # The config reader.
  src/config/config.cpp
  src/config/scenario_keys.cpp
  # The lanes engine: the stages in SIMD lanes, one kernel per path.
  src/lanes/aircraft_step.cpp
  src/lanes/lanes_avx2.cpp
  src/lanes/lanes_avx512.cpp
  src/lanes/lanes_sse2.cpp
  src/lanes/simd.cpp
  # The simulation: a flight's stages, events and world metrics, the driver, the trace.
  src/sim/flight.cpp
  src/sim/flight_events.cpp
  src/sim/flight_world.cpp
  src/sim/fly.cpp
  src/sim/frames.cpp
  src/sim/names.cpp
  src/sim/trace_csv.cpp
  ${WINGMAN_LQR_OBJECT})  # SLICOT, LAPACK and BLAS bound together (CMakeLists.txt)
# The aircraft stage's kernels (docs/ARCHITECTURE.md, "The step in lanes"), one per SIMD path,
# each built for its own instruction set and chosen at run time (simd.cpp). No FMA in our own
# arithmetic on any path (no -mfma here, and -ffp-contract=off holds; FMA only inside SLEEF's
# deterministic `finz` functions, which every path calls): every path then executes the scalar
# path's IEEE operations and gives its bits.
set_source_files_properties(src/lanes/lanes_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
set_source_files_properties(src/lanes/lanes_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f")
# A flight's parts (lib/src/sim/flight*.cpp, fly.cpp, frames.cpp) are one translation unit, as
# they were one file, with internal linkage (sim/flight.h): the driver's calls into a flight's
# stages inline. Compiled apart with external linkage they cost 1.7-1.9 % more instructions a
# scenario; together, 0.3-0.5 % fewer than the one file did (callgrind, docs/PERFORMANCE.md).
set_source_files_properties(src/sim/flight.cpp src/sim/flight_events.cpp src/sim/flight_world.cpp
                            src/sim/fly.cpp src/sim/frames.cpp PROPERTIES UNITY_GROUP flight)
set_target_properties(wingman_core PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
add_library(wingman::core ALIAS wingman_core)
set_target_properties(wingman_core PROPERTIES EXPORT_NAME core OUTPUT_NAME wingman_core
                                              POSITION_INDEPENDENT_CODE ON)
target_include_directories(wingman_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_features(wingman_core PUBLIC cxx_std_20)
target_link_libraries(wingman_core
  PUBLIC Eigen3::Eigen PkgConfig::SLEEF
  PRIVATE ${WINGMAN_YAML_CPP} $<BUILD_INTERFACE:wingman_yaml_reader> ${WINGMAN_LQR_LIBRARIES} $<BUILD_INTERFACE:wingman_warnings>
          $<BUILD_INTERFACE:wingman_fp_policy>)

install(TARGETS wingman_core EXPORT wingmanTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/wingman DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
