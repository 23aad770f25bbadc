# The STM32F405 image, configured by firmware/CMakeLists.txt as an ExternalProject with
# cmake/arm-none-eabi.cmake.  Inputs: IMPASTO_ROOT (source tree), IMPASTO_FW_OUTPUT (.elf).
cmake_minimum_required(VERSION 3.25)
project(impasto_fw_stm32f405 C)
set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
option(IMPASTO_WERROR "Treat warnings as errors" ON)

set(root ${IMPASTO_ROOT})
add_executable(impasto-fw-stm32f405
  startup.c main.c clock.c timer.c usart.c board_stm32.c adc.c xsync.c power.c
  ${root}/firmware/core/core.c ${root}/firmware/core/dose.c ${root}/firmware/core/link.c
  ${root}/firmware/core/sequencer.c
  ${root}/protocol/crc16.c ${root}/protocol/cobs.c ${root}/protocol/frame.c
  ${root}/protocol/messages.c)
target_include_directories(impasto-fw-stm32f405 PRIVATE ${root})
target_compile_options(impasto-fw-stm32f405 PRIVATE -Wall -Wextra -Wpedantic -Wshadow
  -Wno-missing-field-initializers -ffreestanding $<$<BOOL:${IMPASTO_WERROR}>:-Werror>)
target_link_options(impasto-fw-stm32f405 PRIVATE
  -T${CMAKE_CURRENT_SOURCE_DIR}/stm32f405.ld
  -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/impasto-fw-stm32f405.map)
set_target_properties(impasto-fw-stm32f405 PROPERTIES SUFFIX .elf
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/stm32f405.ld)
if(IMPASTO_FW_OUTPUT)
  get_filename_component(out_dir ${IMPASTO_FW_OUTPUT} DIRECTORY)
  set_target_properties(impasto-fw-stm32f405 PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${out_dir})
endif()
# arm-none-eabi-size after each link; the outer build (firmware/CMakeLists.txt) also prints
# flash = text + data and RAM = data + bss on every build through print_usage.cmake.
add_custom_command(TARGET impasto-fw-stm32f405 POST_BUILD
  COMMAND ${CMAKE_SIZE} $<TARGET_FILE:impasto-fw-stm32f405>
  VERBATIM)
