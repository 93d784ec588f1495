add_executable(wingman_bench wingman_bench.cpp tuning_bench.cpp)
target_link_libraries(wingman_bench PRIVATE wingman::core wingman::montecarlo wingman::tuner
                                            benchmark::benchmark wingman_warnings wingman_fp_policy)
target_compile_definitions(wingman_bench PRIVATE WINGMAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# BM_AircraftStep drives the aircraft stage, which is private to wingman_core (lib/src).
target_include_directories(wingman_bench PRIVATE ${PROJECT_SOURCE_DIR}/lib/src)
