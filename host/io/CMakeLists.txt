# impasto_io: booth I/O the daemon drives besides the camera and lamp controller: GPIO lines
# (libgpiod, or in-memory fakes) and the Modbus TCP operator panel.  Each vendor backend is a
# real code path behind its option (IMPASTO_WITH_GPIOD, IMPASTO_WITH_MODBUS); with an option
# off the same API returns kUnsupported.
set(impasto_io_private_deps)
if(IMPASTO_WITH_GPIOD)
  list(APPEND impasto_io_private_deps PkgConfig::LIBGPIOD)
endif()
if(IMPASTO_WITH_MODBUS)
  list(APPEND impasto_io_private_deps PkgConfig::LIBMODBUS)
endif()

impasto_library(impasto_io
  SOURCES fake_lines.cpp gpiod_lines.cpp modbus_panel.cpp
  DEPS impasto_common Threads::Threads
  PRIVATE_DEPS ${impasto_io_private_deps})
set(impasto_io_defs IMPASTO_WITH_GPIOD=$<BOOL:${IMPASTO_WITH_GPIOD}>
                    IMPASTO_WITH_MODBUS=$<BOOL:${IMPASTO_WITH_MODBUS}>)
target_compile_definitions(impasto_io PRIVATE ${impasto_io_defs})

if(BUILD_TESTING)
  impasto_test(impasto_io_test
    SOURCES gpio_lines_test.cpp modbus_panel_test.cpp
    DEPS impasto_io ${impasto_io_private_deps}
    TIMEOUT 30)
  target_compile_definitions(impasto_io_test PRIVATE ${impasto_io_defs})
endif()
