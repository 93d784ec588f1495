# The live page is embedded in the program as bytes: it ships with the binary, the server
# reads no files, and editing cli/live/index.html re-runs the embedding.
set(WINGMAN_LIVE_PAGE ${CMAKE_CURRENT_SOURCE_DIR}/live/index.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${WINGMAN_LIVE_PAGE})
file(READ ${WINGMAN_LIVE_PAGE} WINGMAN_LIVE_PAGE_HEX HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," WINGMAN_LIVE_PAGE_BYTES "${WINGMAN_LIVE_PAGE_HEX}")
configure_file(live_page.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/live_page.cpp @ONLY)

# The programs (cli/programs.h, docs/ARCHITECTURE.md "Programs"): the front `wingman` links
# the core library only and starts the helper that runs a command needing more, so that
# `wingman validate` maps no MPI, Ceres, SQLite or cpp-httplib library (docs/PERFORMANCE.md,
# "Start-up"). The helpers are installed in libexec/wingman; the front finds them beside
# itself (the build tree) or there, relative to its own directory.
file(RELATIVE_PATH WINGMAN_LIBEXEC_REL /prefix/${CMAKE_INSTALL_BINDIR}
     /prefix/${CMAKE_INSTALL_LIBEXECDIR}/wingman)
add_library(wingman_cli_common OBJECT commands.cpp json_out.cpp programs.cpp)
target_include_directories(wingman_cli_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The record schema's header (header-only use: `sim --json` writes its events through it; the
# front links no Monte-Carlo library, which the Programs test checks).
target_include_directories(wingman_cli_common PRIVATE ${PROJECT_SOURCE_DIR}/montecarlo/include)
target_link_libraries(wingman_cli_common PUBLIC wingman::core CLI11::CLI11
                      nlohmann_json::nlohmann_json wingman_warnings wingman_fp_policy)
target_compile_definitions(wingman_cli_common PRIVATE
                           WINGMAN_LIBEXEC_REL="${WINGMAN_LIBEXEC_REL}")

# wingman_program(NAME PARTS... SOURCES... LIBRARIES...): main.cpp built with the parts it holds.
function(wingman_program name)
  cmake_parse_arguments(P "" "" "PARTS;SOURCES;LIBRARIES" ${ARGN})
  add_executable(${name} main.cpp ${P_SOURCES})
  target_link_libraries(${name} PRIVATE wingman_cli_common ${P_LIBRARIES})
  set(defs WINGMAN_CLI_HAVE_MPI=$<BOOL:${WINGMAN_WITH_MPI}>)
  foreach(part IN ITEMS MC MPI TUNE LIVE ANALYSIS)
    list(FIND P_PARTS ${part} at)
    if(at EQUAL -1)
      list(APPEND defs WINGMAN_CLI_${part}=0)
    else()
      list(APPEND defs WINGMAN_CLI_${part}=1)
    endif()
  endforeach()
  target_compile_definitions(${name} PRIVATE ${defs})
endfunction()

wingman_program(wingman)
if(WINGMAN_STATIC_FRONT)
  set_target_properties(wingman PROPERTIES WINGMAN_STATIC ON)
  # Everything static but glibc and SLEEF (Debian ships libsleef shared only).
  target_link_options(wingman PRIVATE -static-libstdc++ -static-libgcc)
endif()
wingman_program(wingman-mc PARTS MC SOURCES mc_commands.cpp json_stats.cpp
                LIBRARIES wingman::montecarlo)
wingman_program(wingman-tune PARTS TUNE SOURCES tune_command.cpp json_stats.cpp
                LIBRARIES wingman::tuner)
wingman_program(wingman-live PARTS LIVE SOURCES live.cpp ${CMAKE_CURRENT_BINARY_DIR}/live_page.cpp
                LIBRARIES PkgConfig::HTTPLIB Threads::Threads)
wingman_program(wingman-analysis PARTS ANALYSIS
                SOURCES estimate_command.cpp falsify_command.cpp sensitivity_command.cpp
                        json_stats.cpp
                LIBRARIES wingman::analysis)
set(WINGMAN_HELPERS wingman-mc wingman-tune wingman-live wingman-analysis)
if(WINGMAN_WITH_MPI)
  wingman_program(wingman-mpi PARTS MPI SOURCES mc_commands.cpp json_stats.cpp
                  LIBRARIES wingman::montecarlo_mpi)
  list(APPEND WINGMAN_HELPERS wingman-mpi)
endif()
set(WINGMAN_HELPERS ${WINGMAN_HELPERS} PARENT_SCOPE)  # the tests depend on them

install(TARGETS wingman RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS ${WINGMAN_HELPERS} RUNTIME DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/wingman)
