# Helpers shared by every project target: warnings, sanitizers, tests.

# Compile-time location of the source tree, so tests and tools find calibration/data and
# ../shared/data without a path baked into any committed file.
set(IMPASTO_SOURCE_DIR ${CMAKE_SOURCE_DIR})

function(impasto_warnings target)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
      $<$<COMPILE_LANGUAGE:CXX>:-Wnon-virtual-dtor> -Wno-missing-field-initializers)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      # GCC 12 at -O3 reports -Wrestrict/-Wstringop-overflow false positives inside
      # libstdc++'s std::string (GCC bug 105329); they are not about project code.
      target_compile_options(${target} PRIVATE -Wno-restrict -Wno-stringop-overflow)
    endif()
    if(IMPASTO_WERROR)
      target_compile_options(${target} PRIVATE -Werror)
    endif()
  endif()
  # A sanitizer report must fail the test that caused it: UBSan does not recover.
  if(IMPASTO_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all
                           -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all)
  endif()
  if(IMPASTO_TSAN)
    target_compile_options(${target} PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=thread)
  endif()
  target_compile_definitions(${target} PRIVATE IMPASTO_SOURCE_DIR="${IMPASTO_SOURCE_DIR}")
endfunction()

# impasto_library(NAME SOURCES ... [DEPS ...]) — a static library of project code.
function(impasto_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR}/host ${CMAKE_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  impasto_warnings(${name})
endfunction()

# impasto_test(NAME SOURCES ... [DEPS ...]) — one GoogleTest binary registered with CTest.
# Each TEST() becomes its own CTest entry; discovery runs at test time, not build time.
function(impasto_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  impasto_warnings(${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR}
    PROPERTIES TIMEOUT ${ARG_TIMEOUT}
               ENVIRONMENT "IMPASTO_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endfunction()
