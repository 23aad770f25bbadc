impasto_library(impasto_common
  SOURCES result.cpp paths.cpp atomic_file.cpp
  DEPS fmt::fmt)
impasto_test(impasto_common_test
  SOURCES result_test.cpp atomic_file_test.cpp
  DEPS impasto_common)
# The durable order of fsync and rename, read from the calls themselves: its own program,
# because syscall_trace.c replaces fsync/rename/renameat2/link/unlink for everything in it.
impasto_test(impasto_durability_test
  SOURCES atomic_file_durability_test.cpp syscall_trace.c
  DEPS impasto_common ${CMAKE_DL_LIBS})
