# impasto_render: the spectral renderer (METHOD.md §6): canvas quad, ray casting with one
# bounce, the Torrance–Sparrow model of reflection.h, a fast linear path and a brute-force
# 61-sample spectral path, colour output and writers, sweeps, exports, and a PTM baseline.
impasto_library(impasto_render
  SOURCES
    scene.cpp
    lights.cpp
    colour_out.cpp
    render_io.cpp
    view.cpp
    response.cpp
    render.cpp
  DEPS impasto_common impasto_spectral impasto_imaging Eigen3::Eigen TBB::tbb
       OpenImageIO::OpenImageIO)
# The archive library is written in parallel; link it when it exists.
if(TARGET impasto_archive)
  target_link_libraries(impasto_render PUBLIC impasto_archive)
endif()

impasto_test(impasto_render_test
  SOURCES
    reflection_test.cpp
    paths_test.cpp
  DEPS impasto_render
  TIMEOUT 60)
if(TARGET impasto_sim)
  target_link_libraries(impasto_render_test PRIVATE impasto_sim)
  target_compile_definitions(impasto_render_test PRIVATE IMPASTO_HAVE_SIM=1)
endif()

# Benchmarks (not tests): speed of the fast and spectral paths, and the held-out-light
# comparison against a per-pixel PTM.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/render_bench.cpp)
add_executable(render_bench render_bench.cpp)
target_link_libraries(render_bench PRIVATE impasto_render benchmark::benchmark)
impasto_warnings(render_bench)
endif()
