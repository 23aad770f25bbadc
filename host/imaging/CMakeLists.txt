# impasto_imaging: image file I/O through OpenImageIO, the stack readers (manifest, DiLiGenT,
# RTI .lp) and writer (manifest), and a small MATLAB v5 reader for DiLiGenT ground truth.
find_package(ZLIB REQUIRED)
# libtiff directly for TIFF frames (tiff_read.h: OpenImageIO 2.4 reads a truncated or
# corrupt TIFF as if whole).
pkg_check_modules(LIBTIFF REQUIRED IMPORTED_TARGET libtiff-4)

impasto_library(impasto_imaging
  SOURCES
    image_io.cpp
    tiff_read.cpp
    mat_v5.cpp
    stack_read.cpp
    diligent.cpp
    rti_lp.cpp
    manifest_read.cpp
    manifest_write.cpp
  DEPS impasto_common impasto_spectral OpenImageIO::OpenImageIO Eigen3::Eigen
  PRIVATE_DEPS ZLIB::ZLIB PkgConfig::LIBTIFF nlohmann_json::nlohmann_json fmt::fmt)

impasto_test(impasto_imaging_test
  SOURCES image_io_test.cpp tiff_read_test.cpp mat_v5_test.cpp diligent_test.cpp manifest_test.cpp
          rti_test.cpp
  DEPS impasto_imaging ZLIB::ZLIB PkgConfig::LIBTIFF
  TIMEOUT 60)
