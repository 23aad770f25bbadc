impasto_library(impasto_common
  SOURCES result.cpp paths.cpp atomic_file.cpp
  DEPS fmt::fmt)
impasto_test(impasto_common_test
  SOURCES result_test.cpp atomic_file_test.cpp
  DEPS impasto_common)
