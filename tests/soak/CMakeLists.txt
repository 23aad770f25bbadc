# The soak (tests/soak/README.md), small: 8 jobs through impastod, impasto-fw-sim and the
# closed-loop sim camera at 160x120 with every fault kind injected once or more (seed 1).
# Fails on any lost or duplicated frame, lamp left on, partial file, ledger under-count, lost
# job or finding.  About 40 s on the 2-core machine (measured); the timeout leaves room for load.
find_program(IMPASTO_PYTHON3 python3)
if(TARGET impasto AND TARGET impastod AND TARGET impasto-fw-sim AND IMPASTO_PYTHON3 AND IMPASTO_WITH_MODBUS)
  add_test(NAME soak_small
    COMMAND ${IMPASTO_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/soak.py --build-dir ${CMAKE_BINARY_DIR}
            --jobs 8 --seed 1 --work ${CMAKE_CURRENT_BINARY_DIR}/soak_small)
  set_tests_properties(soak_small PROPERTIES TIMEOUT 300 LABELS soak PROCESSORS 2)
endif()

# The soak's own checks on made-up folders: each sees the loss it exists to see.
if(IMPASTO_PYTHON3)
  add_test(NAME soak_checks_see_lost_duplicated_partial_and_open
    COMMAND ${IMPASTO_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/booth_state_test.py)
  set_tests_properties(soak_checks_see_lost_duplicated_partial_and_open PROPERTIES TIMEOUT 60 LABELS soak)
endif()
