// Held-out-light prediction against a per-pixel 6-coefficient PTM (Malzbender et al. 2001),
// both fitted on the same 9 lights (issue item 7).  For each dataset: estimate an archive
// from 9 lights, predict every other light's frame (render/predict.h), fit a PTM on the same
// 9 frames, and report PSNR and mean CIEDE2000 against the captured frames.
//   predict_bench [DATA_DIR]   (default: ../shared/data via SharedDataDir())
// Metrics: sRGB stacks (RealRTI JPEGs) on their 8-bit sRGB codes; linear stacks on linear
// codes relative to the white level.  ΔE00 treats camera RGB as linear sRGB (D65), which
// RTI stacks are close to and which is the same for both methods.
#include <cmath>
#include <cstdio>
#include <set>

#include "common/paths.h"
#include "estimator/estimator.h"
#include "imaging/stack_io.h"
#include "render/predict.h"
#include "render/ptm.h"
#include "spectral/colour.h"

namespace impasto::render {
namespace {

// One light near the view axis plus, for each azimuth k·45°, the light nearest to it at
// 40° elevation (the booth's 9-light layout, METHOD.md §2).
std::vector<int> BoothLikeSubset(const imaging::Stack& s) {
  std::vector<int> pick;
  size_t top = 0;
  for (size_t j = 0; j < s.frames.size(); ++j) {
    if (s.frames[j].lamp.direction.z() > s.frames[top].lamp.direction.z()) top = j;
  }
  pick.push_back(static_cast<int>(top + 1));
  for (int k = 0; k < 8; ++k) {
    const double az = k * M_PI / 4, el = 40.0 * M_PI / 180;
    const Eigen::Vector3d want(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    int best = -1;
    double best_dot = -2;
    for (size_t j = 0; j < s.frames.size(); ++j) {
      const int id = static_cast<int>(j + 1);
      if (std::find(pick.begin(), pick.end(), id) != pick.end()) continue;
      const double d = s.frames[j].lamp.direction.normalized().dot(want);
      if (d > best_dot) best_dot = d, best = id;
    }
    pick.push_back(best);
  }
  return pick;
}

struct Score {
  double psnr_db = 0, delta_e = 0;
};

// Values per sample on the comparison scale [0, 1] (8-bit sRGB codes or linear codes).
std::vector<double> Comparable(const imaging::ImageU16& img, const imaging::Stack& s) {
  std::vector<double> v(img.sample_count());
  if (s.encoding == imaging::Encoding::kSrgb) {
    const std::vector<uint8_t> b = EncodeSrgb8(img);
    for (size_t i = 0; i < v.size(); ++i) v[i] = b[i] / 255.0;
  } else {
    for (size_t i = 0; i < v.size(); ++i) v[i] = (img.data()[i] - s.black_level) / (s.white_level - s.black_level);
  }
  return v;
}

Score Compare(const imaging::ImageU16& pred, const imaging::ImageU16& truth, const imaging::Stack& s) {
  const std::vector<double> a = Comparable(pred, s), b = Comparable(truth, s);
  const bool srgb = s.encoding == imaging::Encoding::kSrgb;
  const Eigen::Matrix3d to_xyz = spectral::RgbToXyzMatrix(spectral::RgbSpace::kSrgb);
  double se = 0, de = 0;
  size_t n = 0, px = 0;
  for (size_t p = 0; p < pred.pixel_count(); ++p) {
    if (s.mask && s.mask->data()[p * s.mask->channels()] == 0) continue;
    Eigen::Vector3d ra, rb;
    for (int c = 0; c < 3; ++c) {
      const size_t i = p * 3 + static_cast<size_t>(c);
      se += (a[i] - b[i]) * (a[i] - b[i]);
      ++n;
      ra[c] = srgb ? spectral::SrgbDecode(a[i]) : a[i];
      rb[c] = srgb ? spectral::SrgbDecode(b[i]) : b[i];
    }
    const Eigen::Vector3d white = spectral::WhiteD65();
    de += spectral::DeltaE2000(spectral::XyzToLab(to_xyz * ra, white), spectral::XyzToLab(to_xyz * rb, white));
    ++px;
  }
  return {10.0 * std::log10(1.0 / std::max(se / n, 1e-20)), de / std::max<size_t>(px, 1)};
}

int RunDataset(const std::filesystem::path& dir, std::vector<int> fit) {
  auto all_read = imaging::ReadStack(dir);
  if (!all_read.ok()) {
    std::printf("%s: %s\n", dir.string().c_str(), all_read.error().ToString().c_str());
    return 1;
  }
  Result<imaging::Stack>& all = all_read;
  if (fit.empty()) fit = BoothLikeSubset(*all);
  imaging::Stack sub = *all;
  sub.frames.clear();
  sub.white.clear();
  std::vector<imaging::ImageF> ptm_frames;
  std::vector<Eigen::Vector3d> ptm_lights;
  for (int i : fit) {
    const imaging::Frame& f = all->frames[static_cast<size_t>(i - 1)];
    sub.frames.push_back(f);
    if (!all->white.empty()) sub.white.push_back(all->white[static_cast<size_t>(i - 1)]);
    imaging::ImageF lin(f.image.width(), f.image.height(), 3);
    for (size_t k = 0; k < lin.sample_count(); ++k) {
      lin.data()[k] = static_cast<float>((f.image.data()[k] - all->black_level) / f.lamp.rgb_intensity[k % 3]);
    }
    ptm_frames.push_back(std::move(lin));
    ptm_lights.push_back(f.lamp.direction);
  }
  auto est = estimator::Estimate(sub, {});
  auto ptm = Ptm::Fit(ptm_frames, ptm_lights);
  if (!est.ok() || !ptm.ok()) {
    std::printf("%s: %s\n", dir.string().c_str(),
                (!est.ok() ? est.error() : ptm.error()).ToString().c_str());
    return 1;
  }
  const std::set<int> fit_set(fit.begin(), fit.end());
  Score ours_sum, ptm_sum;
  int n = 0, ours_wins_psnr = 0, ours_wins_de = 0;
  for (size_t j = 0; j < all->frames.size(); ++j) {
    if (fit_set.count(static_cast<int>(j + 1))) continue;
    const imaging::Frame& f = all->frames[j];
    auto ours = PredictFrame(est->archive, *all, j);
    if (!ours.ok()) {
      std::printf("%s: %s\n", dir.string().c_str(), ours.error().ToString().c_str());
      return 1;
    }
    const imaging::ImageF p = ptm->Predict(f.lamp.direction);
    imaging::ImageU16 pu(p.width(), p.height(), 3);
    for (size_t k = 0; k < pu.sample_count(); ++k) {
      const double code = all->black_level + p.data()[k] * f.lamp.rgb_intensity[k % 3];
      pu.data()[k] = static_cast<uint16_t>(std::lround(std::clamp(code, 0.0, std::min(65535.0, all->white_level))));
    }
    const Score a = Compare(*ours, f.image, *all), b = Compare(pu, f.image, *all);
    if (n == 0) {
      // Overall level of the first prediction against its capture, per channel: a scale or
      // white-balance error shows here before it shows in PSNR.
      double so[3] = {0, 0, 0}, st[3] = {0, 0, 0};
      for (size_t k = 0; k < f.image.sample_count(); ++k) {
        so[k % 3] += ours->data()[k];
        st[k % 3] += f.image.data()[k];
      }
      double q = 0, s0 = 0;
      for (size_t k = 0; k < est->archive.confidence.sample_count(); ++k) {
        q += est->archive.confidence.data()[k];
        s0 += est->archive.coefficients[0].data()[k];
      }
      std::printf("  %s first held-out frame %s: predicted/captured sums %.3f %.3f %.3f; lamp "
                  "(%.2f %.2f %.2f); mean Q %.3f, mean σ0 %.3f, SPD(560) %.3g, canvas %.0fx%.0f mm\n",
                  dir.filename().string().c_str(), f.file.c_str(), so[0] / st[0], so[1] / st[1],
                  so[2] / st[2], f.lamp.direction.x(), f.lamp.direction.y(), f.lamp.direction.z(),
                  q / est->archive.confidence.sample_count(), s0 / est->archive.confidence.sample_count(),
                  est->archive.capture_illuminant_spd[32], est->archive.canvas_width_mm,
                  est->archive.canvas_height_mm);
    }
    ours_sum.psnr_db += a.psnr_db;
    ours_sum.delta_e += a.delta_e;
    ptm_sum.psnr_db += b.psnr_db;
    ptm_sum.delta_e += b.delta_e;
    ours_wins_psnr += a.psnr_db > b.psnr_db;
    ours_wins_de += a.delta_e < b.delta_e;
    ++n;
  }
  std::string fit_text;
  for (int i : fit) fit_text += (fit_text.empty() ? "" : ",") + std::to_string(i);
  std::printf("%-10s fit %-28s held out %3d | ours PSNR %6.2f dB dE00 %5.2f | PTM PSNR %6.2f dB "
              "dE00 %5.2f | ours better: PSNR %d/%d, dE00 %d/%d | lobe %s\n",
              dir.filename().string().c_str(), fit_text.c_str(), n, ours_sum.psnr_db / n,
              ours_sum.delta_e / n, ptm_sum.psnr_db / n, ptm_sum.delta_e / n, ours_wins_psnr, n,
              ours_wins_de, n, est->archive.specular.present ? "fitted" : "absent");
  return 0;
}

}  // namespace
}  // namespace impasto::render

int main(int argc, char** argv) {
  std::optional<std::filesystem::path> data =
      argc > 1 ? std::optional<std::filesystem::path>(argv[1]) : impasto::SharedDataDir();
  if (!data) {
    std::printf("no shared data (../shared/data): nothing to measure\n");
    return 0;
  }
  int rc = 0;
  rc |= impasto::render::RunDataset(*data / "realrti/item6", {});
  rc |= impasto::render::RunDataset(*data / "realrti/item1", {});
  rc |= impasto::render::RunDataset(*data / "diligent/ballPNG", {52, 92, 80, 56, 32, 44, 25, 49, 73});
  rc |= impasto::render::RunDataset(*data / "diligent/catPNG", {52, 92, 80, 56, 32, 44, 25, 49, 73});
  return rc;
}
