# impasto_io: booth I/O the daemon drives besides the camera and lamp controller: GPIO lines
# (libgpiod, or in-memory fakes) and the Modbus TCP operator panel.  Each backend is a real code
# path behind its option (IMPASTO_WITH_GPIOD, IMPASTO_WITH_MODBUS); with an option off the same
# API returns kUnsupported.  The panel's server is the project's own (poll(), modbus_server.cpp);
# libmodbus is only the tests' independent client, and `mbpoll` a second one where installed.
set(impasto_io_private_deps)
if(IMPASTO_WITH_GPIOD)
  list(APPEND impasto_io_private_deps PkgConfig::LIBGPIOD)
endif()

set(impasto_io_sources fake_lines.cpp gpiod_lines.cpp ip_network.cpp modbus_pdu.cpp
                       modbus_panel.cpp)
if(IMPASTO_WITH_MODBUS)
  list(APPEND impasto_io_sources modbus_server.cpp)
endif()

impasto_library(impasto_io
  SOURCES ${impasto_io_sources}
  DEPS impasto_common Threads::Threads
  PRIVATE_DEPS ${impasto_io_private_deps})
set(impasto_io_defs IMPASTO_WITH_GPIOD=$<BOOL:${IMPASTO_WITH_GPIOD}>
                    IMPASTO_WITH_MODBUS=$<BOOL:${IMPASTO_WITH_MODBUS}>)
target_compile_definitions(impasto_io PRIVATE ${impasto_io_defs})

if(BUILD_TESTING)
  set(impasto_io_test_sources gpio_lines_test.cpp ip_network_test.cpp modbus_pdu_test.cpp
                              modbus_panel_map_test.cpp)
  set(impasto_io_test_deps impasto_io ${impasto_io_private_deps})
  if(IMPASTO_WITH_MODBUS)
    list(APPEND impasto_io_test_sources modbus_test_client.cpp modbus_panel_test.cpp
                                        modbus_access_test.cpp modbus_server_test.cpp)
    list(APPEND impasto_io_test_deps PkgConfig::LIBMODBUS)
  endif()
  impasto_test(impasto_io_test
    SOURCES ${impasto_io_test_sources}
    DEPS ${impasto_io_test_deps}
    TIMEOUT 60)
  target_compile_definitions(impasto_io_test PRIVATE ${impasto_io_defs})
  # mbpoll (a Modbus master on libmodbus) drives the panel from outside the process where it is
  # installed; its tests skip without it.
  find_program(IMPASTO_MBPOLL mbpoll)
  if(IMPASTO_MBPOLL)
    target_compile_definitions(impasto_io_test PRIVATE IMPASTO_MBPOLL="${IMPASTO_MBPOLL}")
  endif()
endif()
