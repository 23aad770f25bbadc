# The lamp controller firmware.
#  - board/posix: the portable core as a Linux process (bin/impasto-fw-sim), built with the
#    host compiler as part of the normal build; the host's integration tests drive it.
#  - board/stm32f405: the same core cross-compiled with arm-none-eabi-gcc through an
#    ExternalProject, producing firmware/impasto-fw-stm32f405.elf and printing its size.
set(IMPASTO_FW_CORE_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/core/core.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/dose.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/link.c
  ${CMAKE_CURRENT_SOURCE_DIR}/core/sequencer.c
  CACHE INTERNAL "firmware core sources, also compiled by the fuzzer")

add_library(impasto_fw_core STATIC ${IMPASTO_FW_CORE_SOURCES})
target_include_directories(impasto_fw_core PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(impasto_fw_core PUBLIC impasto_protocol)
impasto_warnings(impasto_fw_core)

add_executable(impasto-fw-sim board/posix/main_posix.c board/posix/board_posix.c
  board/posix/link_posix.c board/posix/sim_posix.c)
target_link_libraries(impasto-fw-sim PRIVATE impasto_fw_core)
impasto_warnings(impasto-fw-sim)

if(BUILD_TESTING)
  # The core's state machine against a mock board (core/mock_board.cpp).
  impasto_test(impasto_fw_core_test
    SOURCES core/mock_board.cpp core/sequencer_test.cpp core/core_test.cpp
            core/vectors_test.cpp core/link_test.cpp core/safety_test.cpp core/edges_test.cpp
    DEPS impasto_fw_core impasto_common
    TIMEOUT 30)
endif()

if(IMPASTO_WITH_FIRMWARE)
  find_program(IMPASTO_ARM_GCC arm-none-eabi-gcc)
  if(NOT IMPASTO_ARM_GCC)
    message(WARNING "arm-none-eabi-gcc not found: the STM32F405 firmware is not built")
  else()
    include(ExternalProject)
    ExternalProject_Add(impasto_fw_stm32f405
      SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/board/stm32f405
      BINARY_DIR ${CMAKE_BINARY_DIR}/firmware/stm32f405-build
      CMAKE_ARGS -DCMAKE_TOOLCHAIN_FILE=${CMAKE_SOURCE_DIR}/cmake/arm-none-eabi.cmake
                 -DCMAKE_BUILD_TYPE=MinSizeRel
                 -DIMPASTO_ROOT=${CMAKE_SOURCE_DIR}
                 -DIMPASTO_FW_OUTPUT=${CMAKE_BINARY_DIR}/firmware/impasto-fw-stm32f405.elf
                 -DIMPASTO_WERROR=${IMPASTO_WERROR}
      INSTALL_COMMAND ""
      BUILD_ALWAYS ON
      USES_TERMINAL_BUILD ON)
    set(IMPASTO_FW_ELF ${CMAKE_BINARY_DIR}/firmware/impasto-fw-stm32f405.elf
        CACHE INTERNAL "the cross-built firmware image")
    # Flash and RAM use on every build, not only when the image relinks.
    find_program(IMPASTO_ARM_SIZE arm-none-eabi-size)
    if(IMPASTO_ARM_SIZE)
      ExternalProject_Add_Step(impasto_fw_stm32f405 size
        COMMAND ${CMAKE_COMMAND} -DSIZE=${IMPASTO_ARM_SIZE} -DELF=${IMPASTO_FW_ELF}
                -P ${CMAKE_CURRENT_SOURCE_DIR}/board/stm32f405/print_usage.cmake
        DEPENDEES build
        ALWAYS ON)
    endif()
  endif()
endif()
