// SHA-256 through OpenSSL's libcrypto: a hash is a parser of nothing but it is code where one
// wrong constant goes unnoticed; a well-kept library that others test and fuzz is the safer
// place for it (issue: parsers and primitives a library provides are taken from it).
#include "spectral/sha256.h"

#include <openssl/evp.h>

#include <stdexcept>

namespace impasto::spectral {

std::string Sha256Hex(std::string_view bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), digest, &n, EVP_sha256(), nullptr) != 1 || n != 32) {
    // Only a broken libcrypto gets here; a checksum that cannot be computed must not pass.
    throw std::runtime_error("OpenSSL EVP_Digest(SHA-256) failed");
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex(64, '0');
  for (unsigned i = 0; i < 32; ++i) {
    hex[2 * i] = kHex[digest[i] >> 4];
    hex[2 * i + 1] = kHex[digest[i] & 0xF];
  }
  return hex;
}

}  // namespace impasto::spectral
