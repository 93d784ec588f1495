# The loaders' libFuzzer target (WINGMAN_FUZZ=ON, clang; scripts/fuzz.sh builds and runs it).
add_executable(wingman_fuzz_loaders loaders_fuzz.cpp)
target_link_libraries(wingman_fuzz_loaders PRIVATE wingman::core wingman::montecarlo
                      wingman::tuner wingman_warnings)
target_compile_definitions(wingman_fuzz_loaders PRIVATE
                           WINGMAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_options(wingman_fuzz_loaders PRIVATE -fsanitize=fuzzer)
