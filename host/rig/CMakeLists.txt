# impasto_rig: the C++ client of the lamp controller (protocol/), used by the daemon and
# `impasto rig`.  Transports: serial (termios), unix and TCP sockets.
impasto_library(impasto_rig
  SOURCES transport.cpp clock_sync.cpp sequence_file.cpp link.cpp rig_client.cpp
  DEPS impasto_common impasto_protocol Threads::Threads
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

if(BUILD_TESTING)
  impasto_test(impasto_rig_test
    SOURCES transport_test.cpp clock_sync_test.cpp sequence_file_test.cpp vectors_test.cpp
    DEPS impasto_rig
    TIMEOUT 30)
endif()
