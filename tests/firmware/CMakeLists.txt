# Lamp-controller integration tests: the client against impasto-fw-sim, the real ELF under
# qemu-system-arm, and a short libFuzzer run of the decoder and core.

impasto_test(impasto_fw_sim_test
  SOURCES sim_test.cpp sim_link_test.cpp sim_transport_test.cpp client_fault_test.cpp
          sim_safety_test.cpp
  DEPS impasto_rig impasto_test_support
  TIMEOUT 60)
target_compile_definitions(impasto_fw_sim_test PRIVATE
  IMPASTO_FW_SIM="$<TARGET_FILE:impasto-fw-sim>")
add_dependencies(impasto_fw_sim_test impasto-fw-sim)

include(${CMAKE_CURRENT_SOURCE_DIR}/qemu.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/fuzz.cmake)

# `impasto rig` end to end against the simulator (needs the impasto CLI built).
if(TARGET impasto)
  add_test(NAME cli_rig_against_sim
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_rig_test.sh $<TARGET_FILE:impasto>
            $<TARGET_FILE:impasto-fw-sim> ${CMAKE_SOURCE_DIR}/firmware/examples/quick_nine.json)
  set_tests_properties(cli_rig_against_sim PROPERTIES TIMEOUT 60)
endif()
