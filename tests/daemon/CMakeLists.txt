# impastod end to end (engineer daemon): the daemon against impasto-fw-sim on a unix socket,
# the simulated camera and its Modbus panel on loopback, read with libmodbus's client.
if(TARGET impasto AND TARGET impasto-fw-sim AND TARGET impastod AND IMPASTO_WITH_MODBUS)
  impasto_test(impasto_daemon_integration_test
    SOURCES daemon_fixture.cpp daemon_integration_test.cpp daemon_recovery_test.cpp
    DEPS impasto_daemon impasto_test_support PkgConfig::LIBMODBUS nlohmann_json::nlohmann_json
    TIMEOUT 120)
  target_compile_definitions(impasto_daemon_integration_test PRIVATE
    IMPASTO_CLI="$<TARGET_FILE:impasto>"
    IMPASTO_FW_SIM="$<TARGET_FILE:impasto-fw-sim>"
    IMPASTOD="$<TARGET_FILE:impastod>")
  add_dependencies(impasto_daemon_integration_test impasto impasto-fw-sim impastod)

  # Processing as frames arrive: job k processed while job k+1 captures (docs/daemon.md).
  impasto_test(impasto_daemon_overlap_test
    SOURCES daemon_fixture.cpp daemon_overlap_test.cpp
    DEPS impasto_daemon impasto_test_support PkgConfig::LIBMODBUS nlohmann_json::nlohmann_json
    TIMEOUT 180)
  target_compile_definitions(impasto_daemon_overlap_test PRIVATE
    IMPASTO_CLI="$<TARGET_FILE:impasto>"
    IMPASTO_FW_SIM="$<TARGET_FILE:impasto-fw-sim>"
    IMPASTOD="$<TARGET_FILE:impastod>")
  add_dependencies(impasto_daemon_overlap_test impasto impasto-fw-sim impastod)

  # The host-wired door switch and status light on the file-backed fake GPIO chip.
  impasto_test(impasto_daemon_door_test
    SOURCES daemon_fixture.cpp daemon_door_test.cpp
    DEPS impasto_daemon impasto_test_support PkgConfig::LIBMODBUS nlohmann_json::nlohmann_json
    TIMEOUT 120)
  target_compile_definitions(impasto_daemon_door_test PRIVATE
    IMPASTO_CLI="$<TARGET_FILE:impasto>"
    IMPASTO_FW_SIM="$<TARGET_FILE:impasto-fw-sim>"
    IMPASTOD="$<TARGET_FILE:impastod>")
  add_dependencies(impasto_daemon_door_test impasto impasto-fw-sim impastod)

  # Hardware-timed steps: camera_trigger "controller" with the triggered sim camera.
  impasto_test(impasto_daemon_sequencer_test
    SOURCES daemon_fixture.cpp daemon_sequencer_test.cpp
    DEPS impasto_daemon impasto_test_support PkgConfig::LIBMODBUS nlohmann_json::nlohmann_json
    TIMEOUT 180)
  target_compile_definitions(impasto_daemon_sequencer_test PRIVATE
    IMPASTO_CLI="$<TARGET_FILE:impasto>"
    IMPASTO_FW_SIM="$<TARGET_FILE:impasto-fw-sim>"
    IMPASTOD="$<TARGET_FILE:impastod>")
  add_dependencies(impasto_daemon_sequencer_test impasto impasto-fw-sim impastod)
endif()
