# Prints "flash: N of 1048576 bytes (P%), RAM: M of 131072 bytes (Q%)" from arm-none-eabi-size.
execute_process(COMMAND ${SIZE} --format=berkeley ${ELF} OUTPUT_VARIABLE out)
string(REGEX MATCH "\n[ \t]*([0-9]+)[ \t]+([0-9]+)[ \t]+([0-9]+)" _ "${out}")
math(EXPR flash "${CMAKE_MATCH_1} + ${CMAKE_MATCH_2}")
math(EXPR ram "${CMAKE_MATCH_2} + ${CMAKE_MATCH_3}")
math(EXPR flash_pct "100 * ${flash} / 1048576")
math(EXPR ram_pct "100 * ${ram} / 131072")
message("impasto-fw-stm32f405: flash ${flash} of 1048576 bytes (${flash_pct}%), "
               "RAM ${ram} of 131072 bytes (${ram_pct}%) plus a 4 KiB minimum stack")
