# Helpers shared by the integration suites (firmware, daemon): child processes stopped by
# pid, private temporary directories, waiting for a socket to appear.
add_library(impasto_test_support STATIC child_process.cpp)
target_include_directories(impasto_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
impasto_warnings(impasto_test_support)
