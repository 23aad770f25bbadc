#include "render/exports.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <vector>

#include "common/atomic_file.h"
#include "render/response.h"

namespace impasto::render {

namespace {

Eigen::Vector3d NormalAt(const archive::Archive& a, int x, int y) {
  const double nx = a.normal_x.at(x, y), ny = a.normal_y.at(x, y);
  return {nx, ny, std::sqrt(std::max(0.0, 1.0 - nx * nx - ny * ny))};
}

}  // namespace

imaging::ImageF NormalMapImage(const archive::Archive& a) {
  imaging::ImageF out(a.width(), a.height(), 3);
  for (int y = 0; y < a.height(); ++y) {
    for (int x = 0; x < a.width(); ++x) {
      const Eigen::Vector3d n =
          a.confidence.at(x, y) > 0 ? NormalAt(a, x, y) : Eigen::Vector3d(0, 0, 1);
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = static_cast<float>(0.5 * (n[c] + 1.0));
    }
  }
  return out;
}

imaging::ImageF NormalsImage(const archive::Archive& a) {
  imaging::ImageF out(a.width(), a.height(), 3);
  for (int y = 0; y < a.height(); ++y) {
    for (int x = 0; x < a.width(); ++x) {
      const Eigen::Vector3d n = NormalAt(a, x, y);
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = static_cast<float>(n[c]);
    }
  }
  return out;
}

Result<imaging::ImageF> DiffusePreview(const archive::Archive& a,
                                       const spectral::Spectrum& illuminant,
                                       const spectral::Cmfs& cmfs, const ColourOptions& colour) {
  const ResponseSet xyz = CieXyzResponse(cmfs);
  const LampOperators ops = MakeLampOperators(xyz, illuminant, a.basis);
  IMPASTO_ASSIGN_OR_RETURN(const Eigen::Matrix3d m, OutputMatrix(colour, ops.specular));
  const Eigen::Matrix3d total = m * ops.diffuse;
  imaging::ImageF out(a.width(), a.height(), 3, 0.0f);
  for (int y = 0; y < a.height(); ++y) {
    for (int x = 0; x < a.width(); ++x) {
      if (!(a.confidence.at(x, y) > 0)) continue;
      const Eigen::Vector3d s(a.coefficients[0].at(x, y), a.coefficients[1].at(x, y),
                              a.coefficients[2].at(x, y));
      const Eigen::Vector3d v = total * s;
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = static_cast<float>(v[c]);
    }
  }
  return out;
}

Result<PixelRect> ParseRect(std::string_view spec) {
  const std::string where = "region " + std::string(spec);
  std::vector<int> v;
  size_t pos = 0;
  while (pos <= spec.size()) {
    size_t comma = spec.find(',', pos);
    if (comma == std::string_view::npos) comma = spec.size();
    const std::string_view item = spec.substr(pos, comma - pos);
    int n = 0;
    auto [ptr, ec] = std::from_chars(item.data(), item.data() + item.size(), n);
    if (ec != std::errc() || ptr != item.data() + item.size()) {
      return MakeError(ErrorCode::kInvalidArgument, "'" + std::string(item) + "' is not an integer",
                       where);
    }
    v.push_back(n);
    pos = comma + 1;
  }
  if (v.size() != 2 && v.size() != 4) {
    return MakeError(ErrorCode::kInvalidArgument, "expected X,Y or X,Y,W,H", where);
  }
  PixelRect r{v[0], v[1], v.size() == 4 ? v[2] : 1, v.size() == 4 ? v[3] : 1};
  if (r.width < 1 || r.height < 1) {
    return MakeError(ErrorCode::kOutOfRange, "width and height must be >= 1", where);
  }
  return r;
}

Result<spectral::Spectrum> ReflectanceIn(const archive::Archive& a, const PixelRect& r) {
  const std::string where = "pixels (" + std::to_string(r.x) + ", " + std::to_string(r.y) +
                            ") size " + std::to_string(r.width) + "x" + std::to_string(r.height);
  if (r.x < 0 || r.y < 0 || r.x + r.width > a.width() || r.y + r.height > a.height()) {
    return MakeError(ErrorCode::kOutOfRange,
                     "outside the archive (" + std::to_string(a.width()) + "x" +
                         std::to_string(a.height()) + ")",
                     where);
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (int y = r.y; y < r.y + r.height; ++y) {
    for (int x = r.x; x < r.x + r.width; ++x) {
      if (!(a.confidence.at(x, y) > 0)) continue;
      for (int k = 0; k < 3; ++k) sum[k] += a.coefficients[k].at(x, y);
      ++count;
    }
  }
  if (count == 0) {
    return MakeError(ErrorCode::kNotFound, "no valid pixel (confidence 0 everywhere)", where);
  }
  // Eq. (5) is linear in σ, so the mean spectrum is the spectrum of the mean σ.
  sum /= count;
  spectral::Spectrum s;
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    s[i] = sum[0] * a.basis[0][i] + sum[1] * a.basis[1][i] + sum[2] * a.basis[2][i];
  }
  return s;
}

Status WriteSpectrumCsv(const spectral::Spectrum& s, const std::string& comment,
                        const std::filesystem::path& path) {
  std::string text = "# " + comment + "\nwavelength_nm,reflectance\n";
  char line[64];
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    if (!std::isfinite(s[i])) {
      return MakeError(ErrorCode::kNumerical, "reflectance holds NaN/Inf", path.string());
    }
    std::snprintf(line, sizeof(line), "%.0f,%.6f\n", spectral::kCanonicalGrid.WavelengthNm(i), s[i]);
    text += line;
  }
  return WriteFileAtomically(path, text);
}

}  // namespace impasto::render
