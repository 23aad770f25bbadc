# Runs one parser fuzzer for SECONDS from a copy of CORPUS in WORK (the source corpus is never
# written: libFuzzer adds the inputs it finds to the first corpus directory it is given).
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
file(COPY ${CORPUS}/ DESTINATION ${WORK}/corpus)
execute_process(COMMAND ${FUZZER} -max_total_time=${SECONDS} -max_len=8192 -timeout=20
                        -rss_limit_mb=2048 -print_final_stats=1 ${WORK}/corpus
                WORKING_DIRECTORY ${WORK} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "fuzzer failed (exit ${rc}); the crashing input is in ${WORK}")
endif()
