# impasto_protocol: the C11 wire protocol shared by the host (impasto_rig) and the firmware
# (firmware/core, cross-compiled separately from the same sources).  No OS or HAL calls.
set(IMPASTO_PROTOCOL_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/crc16.c
  ${CMAKE_CURRENT_SOURCE_DIR}/cobs.c
  ${CMAKE_CURRENT_SOURCE_DIR}/frame.c
  ${CMAKE_CURRENT_SOURCE_DIR}/messages.c
  ${CMAKE_CURRENT_SOURCE_DIR}/names.c
  CACHE INTERNAL "protocol sources, also compiled by the firmware build")

add_library(impasto_protocol STATIC ${IMPASTO_PROTOCOL_SOURCES})
target_include_directories(impasto_protocol PUBLIC ${CMAKE_SOURCE_DIR})
set_target_properties(impasto_protocol PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON
                                                  C_EXTENSIONS OFF)
impasto_warnings(impasto_protocol)

if(BUILD_TESTING)
  impasto_test(impasto_protocol_test
    SOURCES protocol_test.cpp vectors_test.cpp
    DEPS impasto_protocol impasto_common
    TIMEOUT 30)
endif()
