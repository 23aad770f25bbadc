# impasto_daemon: the booth daemon's parts (config, spool queue, journal, dose ledger, frame
# checks, job runner, event loop) and the `impastod` executable (docs/daemon.md).
impasto_library(impasto_daemon
  SOURCES config.cpp journal.cpp spool.cpp dose_ledger.cpp frame_check.cpp job_runner.cpp
          job_process.cpp frame_pipeline.cpp daemon.cpp rig_link.cpp frame_store.cpp booth_gpio.cpp
  DEPS impasto_common impasto_imaging impasto_archive impasto_render impasto_estimator
       impasto_calib impasto_rig impasto_capture impasto_io nlohmann_json::nlohmann_json
       Threads::Threads)

# Logging (spdlog behind log.h, so spdlog types stay inside the library) and --check-config.
target_sources(impasto_daemon PRIVATE log.cpp check_config.cpp)
target_link_libraries(impasto_daemon PRIVATE spdlog::spdlog)
# Hardware-timed steps (camera_trigger "controller", docs/daemon.md).
target_sources(impasto_daemon PRIVATE triggered_step.cpp)

add_executable(impastod main.cpp)
target_link_libraries(impastod PRIVATE impasto_daemon CLI11::CLI11)
impasto_warnings(impastod)

if(BUILD_TESTING)
  impasto_test(impasto_daemon_test
    SOURCES config_test.cpp spool_test.cpp journal_test.cpp frame_check_test.cpp dose_ledger_test.cpp
    DEPS impasto_daemon
    TIMEOUT 30)
  # The per-frame pipeline against the after-the-last-frame path, on a simulated stack.
  impasto_test(impasto_frame_pipeline_test
    SOURCES frame_pipeline_test.cpp
    DEPS impasto_daemon impasto_sim impasto_estimator
    TIMEOUT 120)
  target_sources(impasto_daemon_test PRIVATE check_config_test.cpp log_test.cpp booth_gpio_test.cpp)

  # dist/impastod.service, checked by systemd-analyze where it runs (it may not in a container).
  find_program(IMPASTO_SYSTEMD_ANALYZE systemd-analyze)
  if(IMPASTO_SYSTEMD_ANALYZE)
    set(probe ${CMAKE_CURRENT_BINARY_DIR}/unit_probe/impasto-probe.service)
    file(WRITE ${probe} "[Unit]\nDescription=probe\n[Service]\nExecStart=/bin/true\n")
    execute_process(COMMAND ${IMPASTO_SYSTEMD_ANALYZE} verify ${probe}
      RESULT_VARIABLE probe_rc OUTPUT_QUIET ERROR_QUIET TIMEOUT 30)
    if(probe_rc EQUAL 0)
      add_test(NAME impastod_unit_verify
        COMMAND ${CMAKE_SOURCE_DIR}/dist/verify_unit.sh ${IMPASTO_SYSTEMD_ANALYZE}
                ${CMAKE_SOURCE_DIR}/dist/impastod.service $<TARGET_FILE:impastod>)
      set_tests_properties(impastod_unit_verify PROPERTIES TIMEOUT 60)
    endif()
  endif()
endif()
