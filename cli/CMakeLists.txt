add_executable(wingman main.cpp json_out.cpp mc_commands.cpp tune_command.cpp)
target_link_libraries(wingman PRIVATE wingman::core wingman::montecarlo wingman::tuner CLI11::CLI11 nlohmann_json::nlohmann_json
                                      wingman_warnings wingman_fp_policy)
install(TARGETS wingman RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
