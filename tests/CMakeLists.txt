find_package(GTest REQUIRED)
include(GoogleTest)

# Two GoogleTest executables, one a directory, so that a test's label follows from where it
# lives (docs/ARCHITECTURE.md, "Tests"): tests/unit/ needs only the core library (the quick
# loop builds it alone: --target wingman_unit_tests), tests/integration/ the programs too.
add_executable(wingman_unit_tests
  unit/aircraft_step_test.cpp
  unit/airframe_test.cpp
  unit/apf_test.cpp
  unit/avoidance_test.cpp
  unit/command_source_test.cpp
  unit/config_test.cpp
  unit/control_test.cpp
  unit/formation_test.cpp
  unit/handling_test.cpp
  unit/lanes_test.cpp
  unit/linalg_test.cpp
  unit/trace_test.cpp)
target_include_directories(wingman_unit_tests PRIVATE support ${PROJECT_SOURCE_DIR}/lib/src)
target_link_libraries(wingman_unit_tests PRIVATE wingman::core GTest::gtest_main wingman_warnings wingman_yaml_reader
                      wingman_fp_policy)
target_compile_definitions(wingman_unit_tests PRIVATE WINGMAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(wingman_integration_tests
  integration/apf_scenarios_test.cpp
  integration/bad_inputs_test.cpp
  integration/campaign_test.cpp
  integration/cli_test.cpp
  integration/design_test.cpp
  integration/estimate_test.cpp
  integration/events_test.cpp
  integration/falsify_test.cpp
  integration/exposure_test.cpp
  integration/law_variants_test.cpp
  integration/live_test.cpp
  integration/pid_formation_test.cpp
  integration/programs_test.cpp
  integration/reference_test.cpp
  integration/runner_recovery_test.cpp
  integration/runner_test.cpp
  integration/sensitivity_test.cpp
  integration/stats_test.cpp
  integration/tuned_test.cpp
  integration/store_faults_test.cpp
  integration/store_test.cpp
  integration/tuner_test.cpp)
target_include_directories(wingman_integration_tests PRIVATE support ${PROJECT_SOURCE_DIR}/lib/src)
# Any order: the LQR's LAPACK and BLAS are bound inside the core library (lib/CMakeLists.txt),
# so a shared libblas of Ceres or OpenTURNS earlier on the line cannot take their calls (with
# the archives on the line, analysis listed after tuner changed the LQR gains' last bits).
target_link_libraries(wingman_integration_tests PRIVATE wingman::core wingman::montecarlo
                      wingman::tuner wingman::analysis GTest::gtest_main nlohmann_json::nlohmann_json
                      PkgConfig::HTTPLIB wingman_warnings wingman_fp_policy)
target_compile_definitions(wingman_integration_tests PRIVATE
  WINGMAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" WINGMAN_BINARY="$<TARGET_FILE:wingman>")
add_dependencies(wingman_integration_tests wingman ${WINGMAN_HELPERS})
find_package(MPI COMPONENTS CXX)
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  target_compile_definitions(wingman_integration_tests PRIVATE WINGMAN_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()
if(WINGMAN_WITH_MPI)
  target_compile_definitions(wingman_integration_tests PRIVATE WINGMAN_WITH_MPI_HELPER=1)
endif()
# The tests' temporary files (stores, campaigns and traces at fixed names under gtest's
# TempDir(), which reads TEST_TMPDIR) go in a directory of the build directory's own: the
# suites of two build directories run at once (a sanitizer run beside the release one) would
# otherwise write, remove and lock each other's stores in /tmp.
set(WINGMAN_TEST_TMPDIR ${CMAKE_CURRENT_BINARY_DIR}/tmp)
file(MAKE_DIRECTORY ${WINGMAN_TEST_TMPDIR})
# Labels: every test has one of unit, integration, slow and browser (its tier), some a subject
# beside it (reports, build). `ctest --test-dir build -L unit` is the quick loop (README,
# "The tests"; docs/ARCHITECTURE.md, "Tests"): tests/unit/ and the build check, about 3 s.
# slow: what measured over 10 s at `ctest --parallel 2` on the 2-core development machine
# (2026-12-22, loaded by other builds: the size limit and the full file system 17 s each, the
# second writer 11 s, the reports 26 s). The slow gtest cases stay in the integration binary,
# discovered apart by name (one renamed falls back to integration until this list follows).
set(WINGMAN_SLOW_TESTS
    StoreFaults.AStoreAtItsSizeLimitStopsFlyingKeepsItsRowsAndResumesToTheSameBits
    StoreFaults.AFileSystemThatFillsUpStopsTheCampaignAndNothingIsLost
    StoreFaults.ASecondWriterIsRefusedWithTheHolderWhileReadersRead)
list(JOIN WINGMAN_SLOW_TESTS ":" wingman_slow_filter)
gtest_discover_tests(wingman_unit_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT TEST_TMPDIR=${WINGMAN_TEST_TMPDIR} LABELS unit)
gtest_discover_tests(wingman_integration_tests DISCOVERY_TIMEOUT 60
                     TEST_FILTER "-${wingman_slow_filter}"
                     PROPERTIES ENVIRONMENT TEST_TMPDIR=${WINGMAN_TEST_TMPDIR} LABELS integration)
gtest_discover_tests(wingman_integration_tests DISCOVERY_TIMEOUT 60
                     TEST_FILTER "${wingman_slow_filter}"
                     PROPERTIES ENVIRONMENT TEST_TMPDIR=${WINGMAN_TEST_TMPDIR} LABELS slow)
add_test(NAME Reports.CampaignComparisonAndTuningPlot
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reports/reports_test.sh $<TARGET_FILE:wingman>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(Reports.CampaignComparisonAndTuningPlot PROPERTIES LABELS "slow;reports")
# The live page in Debian's headless chromium (skipped when chromium is absent; CI sets
# WINGMAN_REQUIRE_CHROMIUM=1 to make that a failure). Leaves build/browser/live-page.png.
add_test(NAME Browser.LivePage
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/browser/live_browser_test.py
                 $<TARGET_FILE:wingman> ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/browser)
set_tests_properties(Browser.LivePage PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 150 LABELS browser)
# No libm in the simulation library, no shared inline code in the SIMD kernels (the script says
# why). It reads the core library only, as the unit tests do, and takes a second: in the loop.
add_test(NAME Build.NoLibmAndSeparateSimdKernels
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/objects/objects_test.sh $<TARGET_FILE:wingman_core>)
set_tests_properties(Build.NoLibmAndSeparateSimdKernels PROPERTIES LABELS "unit;build")
