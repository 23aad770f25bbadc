# Runs the protocol fuzzer for 5 s from seeds: every golden vector of frames.txt (one frame
# each; the harness opens the session just before its seq) and a few op sequences in the
# harness's input language (fuzz_protocol.c's comment) that reach the sequencer, the dose
# limits, retransmits and resets, which random bytes with a CRC rarely would.
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK}/corpus)

function(write_seed hex path)
  string(LENGTH "${hex}" n)
  set(bytes "")
  math(EXPR last "${n} - 2")
  foreach(pos RANGE 0 ${last} 2)
    string(SUBSTRING "${hex}" ${pos} 2 byte)
    string(APPEND bytes "\\x${byte}")
  endforeach()
  # CMake cannot write raw bytes portably; printf does.
  execute_process(COMMAND printf "${bytes}" OUTPUT_FILE ${path})
endfunction()

file(STRINGS ${VECTORS} lines REGEX "^[a-z]")
set(i 0)
foreach(line ${lines})
  string(REPLACE " " ";" fields "${line}")
  list(GET fields 4 hex)
  write_seed("${hex}" ${WORK}/corpus/seed_${i})
  math(EXPR i "${i} + 1")
endforeach()

set(ops
  # SET_LAMP 4 on, then 24 s of silence: heartbeat loss (or the on-time limit) ends it.
  "f404020401f3f3f3f3f3f3f3f3"
  # LOAD_STEP 0 (lamp 4, settle 10 ms, pulse 100 us, timeout 1 s), RUN_SEQUENCE 1, then
  # X-sync closes and releases while time passes.
  "f4050b0010000a0064000000e803f4060101f0fff0fff2f0fff2f0fff0fff0fff0ff"
  # SET_DOSE_LIMIT all (window 10 s, max on 500 ms, min off 500 ms), lamp 0 on, 3 s: the
  # lowered on-time limit ends it before the heartbeat rule would.
  "f40a0dff10270000f4010000f4010000f404020001f3"
  # SET_LAMP 4 on, the same seq again (a retransmit), then one ahead of the next.
  "f404020401f5ff04020401f50504020400f0ff"
  # Lamp on, a watchdog reset, a new session, CLEAR_SHUTDOWN, HEARTBEAT (re-arm), lamp on.
  "f404020401f704f8f40804fe5aeac1f4020400000000f404020401f0ff"
  # Lamp on, then a current fault far above one lamp's draw.
  "f404020401f6fff0fff0fff0fff0fff0fff0fff0fff0ff")
set(k 0)
foreach(hex ${ops})
  write_seed("${hex}" ${WORK}/corpus/ops_${k})
  math(EXPR k "${k} + 1")
endforeach()

execute_process(COMMAND ${FUZZER} -max_total_time=5 -max_len=512 -print_final_stats=1
                        ${WORK}/corpus
                WORKING_DIRECTORY ${WORK} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "fuzzer failed (exit ${rc}); the crashing input is in ${WORK}")
endif()
