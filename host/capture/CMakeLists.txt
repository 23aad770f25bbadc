# impasto_capture: the Camera interface (capture.h) and its backends — V4L2 and libcamera
# behind IMPASTO_WITH_V4L2 / IMPASTO_WITH_LIBCAMERA, and the simulated camera (stack replay, or
# closed loop on the lamp controller simulator's control socket).
# Only these sources see V4L2 or libcamera types.
set(capture_private_deps "")
if(IMPASTO_WITH_LIBCAMERA)
  list(APPEND capture_private_deps PkgConfig::LIBCAMERA)
endif()

impasto_library(impasto_capture
  SOURCES
    camera.cpp
    pixel_convert.cpp
    sim_camera.cpp
    v4l2_camera.cpp
    v4l2_controls.cpp
    v4l2_formats.cpp
    v4l2_timing.cpp
    libcamera_camera.cpp
    libcamera_controls.cpp
  DEPS impasto_common impasto_imaging
  # OpenCV for cv::demosaicing (raw Bayer), used inside pixel_convert.cpp only.
  PRIVATE_DEPS ${capture_private_deps} Threads::Threads opencv_core opencv_imgproc)
target_compile_definitions(impasto_capture PRIVATE
  IMPASTO_WITH_V4L2=$<BOOL:${IMPASTO_WITH_V4L2}>
  IMPASTO_WITH_LIBCAMERA=$<BOOL:${IMPASTO_WITH_LIBCAMERA}>)

impasto_test(impasto_capture_test
  SOURCES pixel_convert_test.cpp camera_test.cpp sim_camera_test.cpp v4l2_timing_test.cpp
  DEPS impasto_capture
  TIMEOUT 60)

# The libcamera backend's decisions (freshness, read-back, formats, CSI-2 unpacking): no
# libcamera types, so this runs on any machine, camera or not.
impasto_test(impasto_libcamera_controls_test
  SOURCES libcamera_controls_test.cpp
  DEPS impasto_capture
  TIMEOUT 60)
