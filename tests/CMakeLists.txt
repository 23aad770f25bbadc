# Suites beyond the per-library unit tests: integration, fault injection, fuzz, benchmarks.
# Each sub-folder owns its CMakeLists.txt.
foreach(dir support firmware integration daemon fuzz bench demo vivid soak)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
