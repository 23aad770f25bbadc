# libFuzzer over the frame decoder, every message decoder and the firmware core, built with
# clang (the host build uses GCC) by a custom command, and run for a few seconds by CTest.
find_program(IMPASTO_CLANG NAMES clang clang-14)
set(fuzz_bin ${CMAKE_BINARY_DIR}/tests/impasto_fuzz_protocol)
if(IMPASTO_CLANG)
  # The core's sources come from firmware/CMakeLists.txt (IMPASTO_FW_CORE_SOURCES), so a new
  # core file is fuzzed as soon as the firmware builds it.
  set(fuzz_sources ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_protocol.c ${IMPASTO_PROTOCOL_SOURCES}
                   ${IMPASTO_FW_CORE_SOURCES})
  # A custom command does not scan includes: rebuild on any header or schema edit too.
  file(GLOB fuzz_headers CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/protocol/*.h
       ${CMAKE_SOURCE_DIR}/protocol/messages.def ${CMAKE_SOURCE_DIR}/firmware/core/*.h)
  add_custom_command(OUTPUT ${fuzz_bin}
    COMMAND ${IMPASTO_CLANG} -std=c11 -g -O1 -fsanitize=fuzzer,address,undefined
            -fno-sanitize-recover=undefined -Wall -Wextra -Werror -I${CMAKE_SOURCE_DIR}
            ${fuzz_sources} -o ${fuzz_bin}
    DEPENDS ${fuzz_sources} ${fuzz_headers}
    COMMENT "Building the protocol fuzzer with clang"
    VERBATIM)
  add_custom_target(impasto_fuzz_protocol ALL DEPENDS ${fuzz_bin})
  # Seeds: the golden vectors, one file each, so the run starts from well-formed frames, and
  # a few op sequences of the harness (run_fuzz.cmake).
  add_test(NAME fuzz_protocol_5s
    COMMAND ${CMAKE_COMMAND} -DFUZZER=${fuzz_bin}
            -DVECTORS=${CMAKE_SOURCE_DIR}/protocol/vectors/frames.txt
            -DWORK=${CMAKE_BINARY_DIR}/tests/fuzz_protocol_work
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzz.cmake)
  set_tests_properties(fuzz_protocol_5s PROPERTIES TIMEOUT 60)
else()
  add_test(NAME fuzz_protocol_5s COMMAND sh -c "echo 'clang not found: fuzz run skipped'; exit 77")
  set_tests_properties(fuzz_protocol_5s PROPERTIES SKIP_RETURN_CODE 77)
endif()
