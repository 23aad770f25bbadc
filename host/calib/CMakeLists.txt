# impasto_calib: booth calibration — light directions and lamp positions from mirror spheres,
# .lp files, white/dark reference frames, camera linearity, and the versioned bundle the daemon
# and `impasto reconstruct` load (docs/calibration.md).
set(calib_sources
  geometry.cpp
  sphere.cpp
  lights.cpp
  lights_io.cpp
  lp_file.cpp
  white.cpp
  linearity.cpp
  bundle.cpp
  bundle_apply.cpp)
list(FILTER calib_sources INCLUDE REGEX ".")  # TEMP
set(_have "")
foreach(f ${calib_sources})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${f})
    list(APPEND _have ${f})
  endif()
endforeach()
set(calib_sources ${_have})
impasto_library(impasto_calib
  SOURCES ${calib_sources}
  DEPS impasto_common impasto_spectral impasto_imaging opencv_core opencv_imgproc
       Eigen3::Eigen nlohmann_json::nlohmann_json)
# The reflectance basis (item 4) belongs to impasto_estimator; the bundle stores it only when
# that library is part of the build (it is added before calib in host/CMakeLists.txt); the
# bundle itself only copies the basis CSV, so this library does not need it.
if(TARGET impasto_estimator)
  target_link_libraries(impasto_calib PUBLIC impasto_estimator)
  target_compile_definitions(impasto_calib PUBLIC IMPASTO_CALIB_HAS_BASIS=1)
endif()

set(calib_tests "")
foreach(f geometry_test.cpp lights_test.cpp lp_file_test.cpp white_test.cpp linearity_test.cpp bundle_test.cpp)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${f})
    list(APPEND calib_tests ${f})
  endif()
endforeach()
impasto_test(impasto_calib_test
  SOURCES ${calib_tests}
  DEPS impasto_calib
  TIMEOUT 60)
