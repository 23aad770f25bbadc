# The real ELF under qemu-system-arm -M netduinoplus2 (needs the cross-built image).
find_program(IMPASTO_QEMU_ARM qemu-system-arm)
if(TARGET impasto_fw_stm32f405 AND IMPASTO_QEMU_ARM)
  impasto_test(impasto_fw_qemu_test
    SOURCES qemu_test.cpp
    DEPS impasto_rig impasto_test_support
    TIMEOUT 60)
  target_compile_definitions(impasto_fw_qemu_test PRIVATE
    IMPASTO_QEMU_ARM="${IMPASTO_QEMU_ARM}" IMPASTO_FW_ELF="${IMPASTO_FW_ELF}")
  add_dependencies(impasto_fw_qemu_test impasto_fw_stm32f405)
else()
  message(STATUS "QEMU firmware test not built (needs qemu-system-arm and IMPASTO_WITH_FIRMWARE)")
endif()
