# The `impasto` CLI: one file per subcommand (cmd_<name>.cpp defining
# `void impasto::cli::Register_<name>(CLI::App&, CommandContext&)`).  The list of subcommands
# is generated from the files present, so adding a command touches no shared file.
file(GLOB cmd_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
list(SORT cmd_sources)
set(IMPASTO_CMD_DECLS "")
set(IMPASTO_CMD_CALLS "")
foreach(src ${cmd_sources})
  get_filename_component(stem ${src} NAME_WE)
  string(REGEX REPLACE "^cmd_" "" cmd ${stem})
  string(APPEND IMPASTO_CMD_DECLS "void Register_${cmd}(CLI::App& app, CommandContext& ctx);\n")
  string(APPEND IMPASTO_CMD_CALLS "  Register_${cmd}(app, ctx);\n")
endforeach()
configure_file(commands.inc.in ${CMAKE_CURRENT_BINARY_DIR}/generated/cli/commands.inc @ONLY)

set(cli_libs "")
foreach(lib impasto_common impasto_spectral impasto_imaging impasto_archive impasto_render
            impasto_sim impasto_estimator impasto_calib impasto_rig impasto_capture impasto_io
            impasto_daemon)
  if(TARGET ${lib})
    list(APPEND cli_libs ${lib})
  endif()
endforeach()

add_executable(impasto main.cpp command.cpp ${cmd_sources})
target_include_directories(impasto PRIVATE ${CMAKE_SOURCE_DIR}/host
                                           ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(impasto PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json ${cli_libs})
impasto_warnings(impasto)
target_compile_definitions(impasto PRIVATE IMPASTO_VERSION="${PROJECT_VERSION}")
