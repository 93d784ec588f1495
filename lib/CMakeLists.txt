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

add_library(wingman_core STATIC
  src/aircraft_step.cpp
  src/airframe.cpp
  src/apf.cpp
  src/avoidance.cpp
  src/config.cpp
  src/scenario_keys.cpp
  src/control.cpp
  src/formation.cpp
  src/handling.cpp
  src/linalg.cpp
  src/leader.cpp
  src/lanes_avx2.cpp
  src/lanes_avx512.cpp
  src/lanes_sse2.cpp
  src/sim.cpp
  src/simd.cpp
  ${WINGMAN_LQR_OBJECT})  # SLICOT, LAPACK and BLAS bound together (CMakeLists.txt)
# The aircraft stage's kernels (docs/ARCHITECTURE.md, "The step in lanes"), one per SIMD path,
# each built for its own instruction set and chosen at run time (simd.cpp). No FMA in our own
# arithmetic on any path (no -mfma here, and -ffp-contract=off holds; FMA only inside SLEEF's
# deterministic `finz` functions, which every path calls): every path then executes the scalar
# path's IEEE operations and gives its bits.
set_source_files_properties(src/lanes_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
set_source_files_properties(src/lanes_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f")
add_library(wingman::core ALIAS wingman_core)
set_target_properties(wingman_core PROPERTIES EXPORT_NAME core OUTPUT_NAME wingman_core
                                              POSITION_INDEPENDENT_CODE ON)
target_include_directories(wingman_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(wingman_core PUBLIC cxx_std_20)
target_link_libraries(wingman_core
  PUBLIC Eigen3::Eigen PkgConfig::SLEEF
  PRIVATE ${WINGMAN_YAML_CPP} ${WINGMAN_LQR_LIBRARIES} $<BUILD_INTERFACE:wingman_warnings>
          $<BUILD_INTERFACE:wingman_fp_policy>)

install(TARGETS wingman_core EXPORT wingmanTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/wingman DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
