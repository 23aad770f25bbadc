# The spectral and colour core: grids, spectra, table loading, colorimetry.  Every other host
# library builds on it; it depends only on common and Eigen (nlohmann_json reads sidecars;
# OpenSSL's libcrypto computes the tables' SHA-256).
impasto_library(impasto_spectral
  SOURCES
    spectrum.cpp
    resample.cpp
    csv.cpp
    sha256.cpp
    table.cpp
    library.cpp
    colorimetry.cpp
    rgb.cpp
    cct_illuminants.cpp
  DEPS impasto_common Eigen3::Eigen
  PRIVATE_DEPS nlohmann_json::nlohmann_json OpenSSL::Crypto)

impasto_test(impasto_spectral_test
  SOURCES
    spectrum_test.cpp
    library_test.cpp
    table_test.cpp
    golden_test.cpp
    colorimetry_test.cpp
    rgb_test.cpp
    cct_illuminants_test.cpp
    rawtoaces_test.cpp
    test_util.cpp
  DEPS impasto_spectral nlohmann_json::nlohmann_json
  TIMEOUT 60)
