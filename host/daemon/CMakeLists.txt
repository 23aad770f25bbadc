# impasto_daemon: the booth daemon's parts (config, spool queue, journal, dose ledger, frame
# checks, job runner, event loop) and the `impastod` executable (docs/daemon.md).
impasto_library(impasto_daemon
  SOURCES config.cpp journal.cpp spool.cpp dose_ledger.cpp frame_check.cpp job_runner.cpp
          job_process.cpp daemon.cpp
  DEPS impasto_common impasto_imaging impasto_archive impasto_render impasto_estimator
       impasto_calib impasto_rig impasto_capture impasto_io nlohmann_json::nlohmann_json
       Threads::Threads)

add_executable(impastod main.cpp)
target_link_libraries(impastod PRIVATE impasto_daemon CLI11::CLI11)
impasto_warnings(impastod)

if(BUILD_TESTING)
  impasto_test(impasto_daemon_test
    SOURCES config_test.cpp spool_test.cpp journal_test.cpp frame_check_test.cpp
    DEPS impasto_daemon
    TIMEOUT 30)
endif()
