# The live page is embedded in the program as bytes: it ships with the binary, the server
# reads no files, and editing cli/live/index.html re-runs the embedding.
set(WINGMAN_LIVE_PAGE ${CMAKE_CURRENT_SOURCE_DIR}/live/index.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${WINGMAN_LIVE_PAGE})
file(READ ${WINGMAN_LIVE_PAGE} WINGMAN_LIVE_PAGE_HEX HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," WINGMAN_LIVE_PAGE_BYTES "${WINGMAN_LIVE_PAGE_HEX}")
configure_file(live_page.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/live_page.cpp @ONLY)

add_executable(wingman main.cpp json_out.cpp mc_commands.cpp tune_command.cpp live.cpp
                       ${CMAKE_CURRENT_BINARY_DIR}/live_page.cpp)
target_include_directories(wingman PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(wingman PRIVATE wingman::core wingman::montecarlo wingman::tuner CLI11::CLI11 nlohmann_json::nlohmann_json
                                      PkgConfig::HTTPLIB Threads::Threads
                                      wingman_warnings wingman_fp_policy)
install(TARGETS wingman RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
