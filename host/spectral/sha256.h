// SHA-256 (FIPS 180-4), for checking a table against the checksum its sidecar records.
#pragma once

#include <string>
#include <string_view>

namespace impasto::spectral {

// Lower-case hex digest of `bytes`.
std::string Sha256Hex(std::string_view bytes);

}  // namespace impasto::spectral
