# impasto_estimator: from a capture stack to an archive (METHOD.md eqs 2-18), in-process for
# the CLI and the daemon.  Sources are globbed so every stage file joins automatically;
# *_test.cpp go into one GoogleTest binary, *_bench.cpp into benchmark binaries that are NOT
# registered with CTest (they are run by bench/run_estimator_bench.sh).
file(GLOB estimator_all CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
set(estimator_sources "")
set(estimator_tests "")
set(estimator_benches "")
foreach(src ${estimator_all})
  if(src MATCHES "_test\\.cpp$")
    list(APPEND estimator_tests ${src})
  elseif(src MATCHES "_bench\\.cpp$")
    list(APPEND estimator_benches ${src})
  else()
    list(APPEND estimator_sources ${src})
  endif()
endforeach()
list(SORT estimator_sources)
list(SORT estimator_tests)

# Libraries below this one that exist in this tree (host/CMakeLists.txt adds them first).
set(estimator_project_deps "")
foreach(lib impasto_common impasto_spectral impasto_imaging impasto_archive)
  if(TARGET ${lib})
    list(APPEND estimator_project_deps ${lib})
  endif()
endforeach()

impasto_library(impasto_estimator
  SOURCES ${estimator_sources}
  DEPS ${estimator_project_deps} Eigen3::Eigen Ceres::ceres opencv_core opencv_imgproc
       TBB::tbb
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

# The fast path's AVX-512/AVX2 clones have FMA, and GCC contracts a·b + c into it by default
# even in ISO C++ mode; the scalar path (baseline x86-64) has none.  Off, both round alike
# and the fast path reproduces the scalar path's bits (fast_pass.cpp, fast_pass_test.cpp).
# -fno-math-errno: std::sqrt of a negative would set errno, a branch that stops the loops
# from vectorising; the value (NaN) is the same, and the pixel goes to the scalar path.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/fast_pass.cpp ${CMAKE_CURRENT_SOURCE_DIR}/fast_select.cpp PROPERTIES
                            COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")

if(estimator_tests)
  impasto_test(impasto_estimator_test
    SOURCES ${estimator_tests}
    DEPS impasto_estimator nlohmann_json::nlohmann_json
    TIMEOUT 60)
endif()

foreach(bench ${estimator_benches})
  get_filename_component(stem ${bench} NAME_WE)
  add_executable(impasto_${stem} ${bench})
  set_target_properties(impasto_${stem} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
  target_link_libraries(impasto_${stem} PRIVATE impasto_estimator benchmark::benchmark
                        nlohmann_json::nlohmann_json)
  impasto_warnings(impasto_${stem})
endforeach()
