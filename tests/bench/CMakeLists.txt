# Benchmark programs (not CTest tests): run by tests/bench/run_bench.sh (`./booth bench`).
if(TARGET impasto_estimator)
  add_executable(impasto_bench_spectral spectral_recovery_bench.cpp)
  set_target_properties(impasto_bench_spectral PROPERTIES
    RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
  target_link_libraries(impasto_bench_spectral PRIVATE impasto_estimator impasto_spectral)
  impasto_warnings(impasto_bench_spectral)
endif()
