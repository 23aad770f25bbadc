// The stack manifest's schema constants (docs/manifest.md), shared by its reader and writer.
// Internal to impasto_imaging.
#pragma once

namespace impasto::imaging::internal {

inline constexpr const char* kManifestName = "manifest.json";
inline constexpr const char* kManifestFormat = "impasto-stack";
// Bumped on any incompatible change; the reader refuses versions it does not know.
inline constexpr int kManifestVersion = 1;

}  // namespace impasto::imaging::internal
