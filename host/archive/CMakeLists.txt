# impasto_archive: the OpenEXR archive of one reconstructed painting (docs/archive-format.md).
impasto_library(impasto_archive
  SOURCES archive.cpp archive_header.cpp
  DEPS impasto_imaging impasto_spectral
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

impasto_test(impasto_archive_test
  SOURCES archive_test.cpp
  DEPS impasto_archive
  TIMEOUT 60)
