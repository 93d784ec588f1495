cmake_minimum_required(VERSION 3.22)
project(wingman VERSION 0.1.0 DESCRIPTION "Formation-flight evaluation and tuning" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(WINGMAN_WERROR "Treat compiler warnings as errors" OFF)
option(WINGMAN_BUILD_TESTS "Build the tests" ON)
option(WINGMAN_BUILD_BENCH "Build the benchmarks (Google Benchmark)" ON)
# The loaders' libFuzzer target with ASan and UBSan, every library instrumented for coverage
# (clang only; a build directory of its own: scripts/fuzz.sh).
option(WINGMAN_FUZZ "Build the libFuzzer target of the config loaders (clang)" OFF)
# A sanitizer build: address (ASan + UBSan) or thread (TSan); scripts/sanitize.sh.
set(WINGMAN_SANITIZE "" CACHE STRING "Sanitizer build: address or thread (empty: none)")

# Bitwise reproducibility policy: results must not depend on how the compiler contracts or
# reorders floating-point arithmetic. Flags that break it are refused.
foreach(flags IN ITEMS CMAKE_CXX_FLAGS CMAKE_CXX_FLAGS_RELEASE CMAKE_CXX_FLAGS_RELWITHDEBINFO
                       CMAKE_CXX_FLAGS_DEBUG)
  if("${${flags}}" MATCHES "fast-math|-Ofast|-ffp-contract=fast|-funsafe-math|-fassociative-math")
    message(FATAL_ERROR "${flags} contains '${CMAKE_MATCH_0}', which breaks wingman's bitwise "
                        "reproducibility; remove it (see docs/ARCHITECTURE.md).")
  endif()
endforeach()

add_library(wingman_warnings INTERFACE)
target_compile_options(wingman_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       $<$<BOOL:${WINGMAN_WERROR}>:-Werror>)
# GCC 12 reports a false -Wrestrict inside libstdc++'s string concatenation at -O2 and above
# (GCC bug 105651); it says nothing about our code.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(wingman_warnings INTERFACE -Wno-restrict)
endif()
if(WINGMAN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "WINGMAN_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -g)
  add_link_options(-fsanitize=address,undefined)
endif()
if(WINGMAN_SANITIZE STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
elseif(WINGMAN_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -g)
  add_link_options(-fsanitize=thread)
elseif(NOT WINGMAN_SANITIZE STREQUAL "")
  message(FATAL_ERROR "WINGMAN_SANITIZE: expected address or thread, got ${WINGMAN_SANITIZE}")
endif()
# OpenMP for a static library: the build's own programs take the compiler's flags; an installed
# consumer, whose compiler may be another (GCC against this clang build), links the runtime these
# objects were compiled for (LLVM's libomp, GCC's libgomp) by its path, not its own compiler's.
find_package(OpenMP REQUIRED)
function(wingman_link_openmp target)
  set(runtime "")
  foreach(lib IN LISTS OpenMP_CXX_LIBRARIES)
    list(APPEND runtime "$<INSTALL_INTERFACE:${lib}>")
  endforeach()
  target_link_libraries(${target} PRIVATE $<BUILD_INTERFACE:OpenMP::OpenMP_CXX>
                        INTERFACE ${runtime})
endfunction()

add_library(wingman_fp_policy INTERFACE)
target_compile_options(wingman_fp_policy INTERFACE -ffp-contract=off -fno-fast-math)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
# cpp-httplib (wingman live) as Debian builds it: a shared library whose header must see the
# same configuration macros (OpenSSL, zlib, Brotli), which its pkg-config file carries.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
find_package(Threads REQUIRED)
# SLEEF's deterministic functions (lib/include/wingman/math.h): the same bits in scalar code and
# in every vector extension, whatever the machine's libm.
pkg_check_modules(SLEEF REQUIRED IMPORTED_TARGET GLOBAL sleef)
# xsimd (the lane types of the aircraft stage, lib/src/lane.h) is header-only; its CMake
# package would add a link to xtl, which it does not need.
include(CheckIncludeFileCXX)
check_include_file_cxx(xsimd/xsimd.hpp WINGMAN_HAVE_XSIMD)
if(NOT WINGMAN_HAVE_XSIMD)
  message(FATAL_ERROR "xsimd/xsimd.hpp not found: install libxsimd-dev (scripts/install-deps.sh)")
endif()
# The LQR design (SLICOT SB02MD) is the one user of LAPACK and BLAS. Debian switches
# libblas.so.3 / liblapack.so.3 to whichever implementation has the highest priority (ATLAS
# arrives with Ceres, OpenBLAS with other packages), and each rounds differently in the last
# bits. Linking SLICOT with the static reference LAPACK and BLAS makes every gain, and so
# every run, the same whatever the machine's BLAS alternative.
find_library(SLICOT_STATIC_LIBRARY NAMES libslicot.a REQUIRED)
find_library(REFERENCE_LAPACK NAMES liblapack.a REQUIRED NO_DEFAULT_PATH
             PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/lapack /usr/lib/lapack)
find_library(REFERENCE_BLAS NAMES libblas.a REQUIRED NO_DEFAULT_PATH
             PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/blas /usr/lib/blas)
find_library(GFORTRAN_LIBRARY NAMES gfortran libgfortran.so.5 REQUIRED
             HINTS /usr/lib/gcc/${CMAKE_LIBRARY_ARCHITECTURE}/12)
# The front program `wingman` (cli/programs.h) is linked statically: no dynamic loader, no
# relocations of libstdc++ and friends, a third of the page faults; `wingman validate` starts
# in a few milliseconds (docs/PERFORMANCE.md, "Start-up"). A target that sets the property
# WINGMAN_STATIC gets the static archives of the core library's dependencies instead of the
# shared ones. Sanitizer and fuzzing builds cannot link statically: off for them.
option(WINGMAN_STATIC_FRONT "Link the front program wingman statically (fast start-up)" ON)
if(WINGMAN_SANITIZE OR WINGMAN_FUZZ)
  set(WINGMAN_STATIC_FRONT OFF)
endif()
if(WINGMAN_STATIC_FRONT)
  find_library(YAML_CPP_STATIC_LIBRARY NAMES libyaml-cpp.a)
  find_library(GFORTRAN_STATIC_LIBRARY NAMES libgfortran.a
               HINTS /usr/lib/gcc/${CMAKE_LIBRARY_ARCHITECTURE}/12)
  find_library(QUADMATH_STATIC_LIBRARY NAMES libquadmath.a
               HINTS /usr/lib/gcc/${CMAKE_LIBRARY_ARCHITECTURE}/12)
  if(NOT YAML_CPP_STATIC_LIBRARY OR NOT GFORTRAN_STATIC_LIBRARY OR NOT QUADMATH_STATIC_LIBRARY)
    message(STATUS "wingman: static yaml-cpp, gfortran or quadmath archive not found; the "
                   "front program is linked dynamically")
    set(WINGMAN_STATIC_FRONT OFF)
  endif()
endif()
set(wingman_static $<BOOL:$<TARGET_PROPERTY:WINGMAN_STATIC>>)
if(WINGMAN_STATIC_FRONT)
  set(WINGMAN_YAML_CPP $<IF:${wingman_static},${YAML_CPP_STATIC_LIBRARY},yaml-cpp>)
  set(WINGMAN_FORTRAN_RUNTIME $<IF:${wingman_static},${GFORTRAN_STATIC_LIBRARY},${GFORTRAN_LIBRARY}>
                              $<${wingman_static}:${QUADMATH_STATIC_LIBRARY}>)
else()
  set(WINGMAN_YAML_CPP yaml-cpp)
  set(WINGMAN_FORTRAN_RUNTIME ${GFORTRAN_LIBRARY})
endif()
# SLICOT with the reference LAPACK and BLAS, linked once into one object (`ld -r`, only the
# members SB02MD needs) whose one global symbol is sb02md_ (objcopy): its LAPACK and BLAS calls
# are bound inside it, so no link line can hand them to a shared libblas that comes earlier
# (Ceres's and OpenTURNS's bring one; with the archives on the line, the order of two
# libraries in a test binary's target_link_libraries changed the LQR gains' last bits). The
# object is made beside the core library, whose archive it joins (lib/CMakeLists.txt); only
# the Fortran runtime and libm stay to link.
set(WINGMAN_LQR_LIBRARIES ${WINGMAN_FORTRAN_RUNTIME} m)

include(GNUInstallDirs)  # before the targets: their install paths use it
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE WINGMAN_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET RESULT_VARIABLE git_rc)
if(NOT git_rc EQUAL 0 OR WINGMAN_GIT_REVISION STREQUAL "")
  set(WINGMAN_GIT_REVISION "unknown")
endif()

add_subdirectory(lib)
add_subdirectory(montecarlo)
add_subdirectory(tuner)
add_subdirectory(analysis)
add_subdirectory(cli)

if(WINGMAN_FUZZ)
  add_subdirectory(fuzz)
endif()

if(WINGMAN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

if(WINGMAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/wingmanConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/wingmanConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/wingman)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/wingmanConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/wingmanConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/wingmanConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/wingman)
install(EXPORT wingmanTargets NAMESPACE wingman::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/wingman)
