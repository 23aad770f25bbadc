# impasto_render: the spectral renderer (METHOD.md §6): canvas quad, ray casting with one
# bounce, the Torrance–Sparrow model of reflection.h, a fast linear path and a brute-force
# 61-sample spectral path, colour output and writers, sweeps, exports, and a PTM baseline.
impasto_library(impasto_render
  SOURCES
    scene.cpp
    lights.cpp
    colour_out.cpp
    render_io.cpp
    sweep.cpp
    exports.cpp
    ptm.cpp
    render_command.cpp
    predict.cpp
    view.cpp
    response.cpp
    fast_encode.cpp
    fast_gather.cpp
    fast_prepare.cpp
    fast_ortho.cpp
    fast_view.cpp
    render.cpp
  DEPS impasto_common impasto_spectral impasto_imaging Eigen3::Eigen TBB::tbb
       OpenImageIO::OpenImageIO)
# The fused fast path's row loops (fast_simd.h): without -fno-trapping-math GCC will not
# if-convert a float conversion or a table load under a select, and leaves the loop scalar
# (the flag only lets the compiler ignore FP exception flags, which no project code reads);
# -fno-math-errno lets it inline a vector square root (sqrt never sets errno on the sums of
# squares it is given).  No -march: the wide code is picked at run time.
set_source_files_properties(fast_encode.cpp fast_gather.cpp fast_ortho.cpp fast_view.cpp PROPERTIES
  COMPILE_OPTIONS "-fno-trapping-math;-fno-math-errno")
# The gather must round as Canvas::Sample does in the baseline build, so its AVX2/AVX-512
# clones may not fuse a·b + c into one FMA: its float normals are then bit-identical to
# Sample's whatever the CPU (fast_kernel_test.cpp).  The shading (fast_ortho.cpp) keeps
# GCC's default contraction: FMAs halve its polynomial work.
set_source_files_properties(fast_gather.cpp PROPERTIES
  COMPILE_OPTIONS "-fno-trapping-math;-fno-math-errno;-ffp-contract=off")
# The archive library is written in parallel; link it when it exists.
if(TARGET impasto_archive)
  target_link_libraries(impasto_render PUBLIC impasto_archive)
endif()

impasto_test(impasto_render_test
  SOURCES
    reflection_test.cpp
    paths_test.cpp
    scene_test.cpp
    colour_out_test.cpp
    sim_match_test.cpp
    ptm_test.cpp
    bad_input_test.cpp
    fast_kernel_test.cpp
    render_command_test.cpp
  DEPS impasto_render
  TIMEOUT 60)
# The simulator (added after render, host/CMakeLists.txt) is linked once every folder is
# configured, so sim_match_test.cpp can compare against its noise-free frames.
function(impasto_render_link_sim)
  if(TARGET impasto_sim)
    target_link_libraries(impasto_render_test PRIVATE impasto_sim)
    target_compile_definitions(impasto_render_test PRIVATE IMPASTO_HAVE_SIM=1)
  endif()
  # Held-out-light prediction versus PTM on real data: needs the estimator (a tool, not a
  # dependency of impasto_render).
  if(TARGET impasto_estimator)
    add_executable(predict_bench ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/predict_bench.cpp)
    target_link_libraries(predict_bench PRIVATE impasto_render impasto_estimator)
    impasto_warnings(predict_bench)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL impasto_render_link_sim)

# Benchmarks (not tests): speed of the fast and spectral paths, and the held-out-light
# comparison against a per-pixel PTM.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/render_bench.cpp)
add_executable(render_bench render_bench.cpp)
target_link_libraries(render_bench PRIVATE impasto_render benchmark::benchmark)
impasto_warnings(render_bench)
endif()
