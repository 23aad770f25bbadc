# impasto_calib: booth calibration — light directions and lamp positions from mirror spheres,
# .lp files, white/dark reference frames, camera linearity, and the versioned bundle the daemon
# and `impasto reconstruct` load (docs/calibration.md).
impasto_library(impasto_calib
  SOURCES geometry.cpp sphere.cpp highlight.cpp lights.cpp lights_io.cpp lp_file.cpp white.cpp white_io.cpp
          linearity.cpp linearity_io.cpp bundle.cpp bundle_apply.cpp
  DEPS impasto_common impasto_spectral impasto_imaging opencv_core opencv_imgproc
       Eigen3::Eigen nlohmann_json::nlohmann_json)
# The reflectance basis (item 4) belongs to impasto_estimator (estimator/basis.h); the bundle
# only copies the basis CSV, so this library does not link it.  `impasto calibrate basis` does
# (the CLI links every impasto_* library): it is offered when impasto_estimator is part of the
# build (added before calib), which this definition tells cmd_calibrate.cpp.
if(TARGET impasto_estimator)
  target_compile_definitions(impasto_calib INTERFACE IMPASTO_CALIB_HAS_BASIS=1)
endif()

impasto_test(impasto_calib_test
  SOURCES geometry_test.cpp lights_test.cpp lp_file_test.cpp white_test.cpp
          linearity_test.cpp bundle_test.cpp
  DEPS impasto_calib
  TIMEOUT 60)
