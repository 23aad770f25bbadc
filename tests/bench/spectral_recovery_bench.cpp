// Benchmark case "spectral recovery" (issue 6): reflectances captured as camera RGB under the
// capture illuminant A, recovered, and re-rendered under D65 — through every camera in
// calibration/data, on the ColorChecker (N Ohta) and the CIE 2017 samples.
//
// Methods side by side, one ΔE00 code for all:
//  * basis3  — the booth's estimate: ρ′ = H σ, σ̂ = H⁻¹ρ′ (METHOD.md eqs 7–9) with a 3-basis
//              built by PCA without mean removal from the rawtoaces190 training set only (so
//              both test sets are out of sample);
//  * wiener  — Wiener estimation from the same RGB with the training set's correlation
//              matrix K: ŝ = K Aᵀ (A K Aᵀ + σ_n² I)⁻¹ ρ′;
//  * cs_*    — colour-science's recoveries, given the TRUE XYZ under A (which flatters them),
//              read from the CSVs spectral_recovery_cs.py wrote (camera-independent).
// Writes one CSV row per (set, camera, method) to stdout.
//
// Usage: impasto_bench_spectral [CS_DIR]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "estimator/basis.h"
#include "estimator/reflectance.h"
#include "spectral/colour.h"
#include "spectral/library.h"

namespace {

using impasto::spectral::Spectrum;
constexpr int kN = impasto::spectral::kNumSamples;

struct Errors {
  double de_a_mean = 0, de_a_p95 = 0, de_d65_mean = 0, de_d65_median = 0, de_d65_p95 = 0;
  double rmse_mean = 0;
};

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

struct Colorimetry {
  impasto::spectral::Cmfs cmfs;
  Spectrum a, d65;
  Eigen::Vector3d white_a, white_d65;
};

Errors Score(const Colorimetry& c, const std::vector<Spectrum>& truth,
             const std::vector<Spectrum>& estimate) {
  namespace sp = impasto::spectral;
  std::vector<double> de_a, de_d65;
  double rmse = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    const auto lab = [&](const Spectrum& s, const Spectrum& e, const Eigen::Vector3d& w) {
      return sp::XyzToLab(sp::ReflectanceToXyz(s, e, c.cmfs), w);
    };
    de_a.push_back(sp::DeltaE2000(lab(truth[i], c.a, c.white_a), lab(estimate[i], c.a, c.white_a)));
    de_d65.push_back(
        sp::DeltaE2000(lab(truth[i], c.d65, c.white_d65), lab(estimate[i], c.d65, c.white_d65)));
    double e2 = 0;
    for (int l = 0; l < kN; ++l) e2 += (truth[i][l] - estimate[i][l]) * (truth[i][l] - estimate[i][l]);
    rmse += std::sqrt(e2 / kN);
  }
  Errors e;
  const auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / v.size();
  };
  e.de_a_mean = mean(de_a);
  e.de_a_p95 = Percentile(de_a, 0.95);
  e.de_d65_mean = mean(de_d65);
  e.de_d65_median = Percentile(de_d65, 0.5);
  e.de_d65_p95 = Percentile(de_d65, 0.95);
  e.rmse_mean = truth.empty() ? 0.0 : rmse / truth.size();
  return e;
}

void PrintRow(const std::string& set, const std::string& camera, const std::string& method,
              const Errors& e, double us_per_sample, const std::string& note) {
  std::printf("%s,%s,%s,%.4f,%.4f,%.4f,%.4f,%.4f,%.5f,%.3f,%s\n", set.c_str(), camera.c_str(),
              method.c_str(), e.de_a_mean, e.de_a_p95, e.de_d65_mean, e.de_d65_median,
              e.de_d65_p95, e.rmse_mean, us_per_sample, note.c_str());
}

// A: 3×61 system matrix of the camera under E, each row divided by the white's response,
// so that ρ′ = A s is in the white-board units of eq. (6).
Eigen::Matrix<double, 3, kN> SystemMatrix(const impasto::spectral::CameraSensitivities& cam,
                                          const Spectrum& e) {
  Eigen::Matrix<double, 3, kN> a;
  for (int i = 0; i < 3; ++i) {
    const Spectrum& r = cam.rgb[static_cast<size_t>(i)];
    const double white = impasto::spectral::Integrate(e, r);
    for (int l = 0; l < kN; ++l) a(i, l) = e[l] * r[l] * impasto::spectral::kStepNm / white;
  }
  return a;
}

template <typename F>
double MicrosPerSample(size_t n, F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  const auto t1 = std::chrono::steady_clock::now();
  return std::chrono::duration<double, std::micro>(t1 - t0).count() / std::max<size_t>(n, 1);
}

}  // namespace

int main(int argc, char** argv) {
  namespace sp = impasto::spectral;
  namespace est = impasto::estimator;
  const std::filesystem::path cs_dir = argc > 1 ? argv[1] : "";
  auto die = [](const impasto::Error& e) {
    std::fprintf(stderr, "impasto_bench_spectral: %s\n", e.ToString().c_str());
    return 1;
  };
  Colorimetry c;
  auto cmfs = sp::LoadObserver();
  auto a = sp::LoadIlluminant("A");
  auto d65 = sp::LoadIlluminant("D65");
  if (!cmfs.ok()) return die(cmfs.error());
  if (!a.ok()) return die(a.error());
  if (!d65.ok()) return die(d65.error());
  c.cmfs = *cmfs;
  c.a = *a;
  c.d65 = *d65;
  c.white_a = sp::WhitePoint(c.a, c.cmfs);
  c.white_d65 = sp::WhitePoint(c.d65, c.cmfs);

  auto training = sp::LoadReflectanceSet("rawtoaces190");
  if (!training.ok()) return die(training.error());
  auto basis = est::BuildPcaBasis({&*training}, 3);
  if (!basis.ok()) return die(basis.error());
  // Wiener prior: the training set's (uncentred) correlation matrix.
  Eigen::Matrix<double, kN, kN> k = Eigen::Matrix<double, kN, kN>::Zero();
  for (const Spectrum& s : training->spectra()) {
    Eigen::Map<const Eigen::Matrix<double, kN, 1>> v(s.values().data());
    k += v * v.transpose();
  }
  k /= static_cast<double>(training->size());
  // Noise variance of ρ′ assumed by Wiener: (0.5 % of white)², a 12-bit camera's shot noise
  // near mid-grey; the estimate barely depends on it in this range.
  const double noise_var = 0.005 * 0.005;

  std::printf("set,camera,method,de00_A_mean,de00_A_p95,de00_D65_mean,de00_D65_median,"
              "de00_D65_p95,spectral_rmse,us_per_sample,note\n");
  for (const std::string set_name : {"colorchecker", "cie2017"}) {
    auto set = sp::LoadReflectanceSet(set_name);
    if (!set.ok()) return die(set.error());
    const std::vector<Spectrum>& truth = set->spectra();
    for (const std::string& cam_name : sp::CameraNames()) {
      auto cam = sp::LoadCamera(cam_name);
      if (!cam.ok()) return die(cam.error());
      const Eigen::Matrix<double, 3, kN> sys = SystemMatrix(*cam, c.a);
      std::vector<Eigen::Vector3d> rho;
      for (const Spectrum& s : truth) {
        rho.push_back(sys * Eigen::Map<const Eigen::Matrix<double, kN, 1>>(s.values().data()));
      }
      auto model = est::ReflectanceModel::Create(*cam, c.a, *basis);
      if (!model.ok()) return die(model.error());
      std::vector<Spectrum> ours(truth.size());
      const double us_ours = MicrosPerSample(truth.size(), [&] {
        for (size_t i = 0; i < truth.size(); ++i) {
          const Eigen::Vector3d sigma = model->Solve(rho[i]);
          ours[i] = est::Reconstruct(*basis, {sigma[0], sigma[1], sigma[2]});
        }
      });
      PrintRow(set_name, cam->name, "basis3", Score(c, truth, ours), us_ours,
               "camera RGB only; basis from rawtoaces190");
      std::vector<Spectrum> wiener(truth.size());
      const double us_wiener = MicrosPerSample(truth.size(), [&] {
        const Eigen::Matrix3d gram =
            sys * k * sys.transpose() + noise_var * Eigen::Matrix3d::Identity();
        const Eigen::Matrix<double, kN, 3> w = k * sys.transpose() * gram.inverse();
        for (size_t i = 0; i < truth.size(); ++i) {
          Eigen::Matrix<double, kN, 1> s = w * rho[i];
          for (int l = 0; l < kN; ++l) wiener[i][l] = s[l];
        }
      });
      PrintRow(set_name, cam->name, "wiener", Score(c, truth, wiener), us_wiener,
               "camera RGB only; prior from rawtoaces190");
    }
    if (cs_dir.empty()) continue;
    for (const std::string method : {"otsu2018", "jakob2019", "mallett2019"}) {
      const auto path = cs_dir / ("cs_" + method + "_" + set_name + ".csv");
      if (!std::filesystem::exists(path)) continue;
      auto rec = sp::LoadSpectralTable(path);
      if (!rec.ok()) return die(rec.error());
      // A quick run recovers a subset (spectral_recovery_cs.py --quick): each recovered
      // spectrum is scored against the set's sample of the same name.
      std::vector<Spectrum> truth_sub;
      for (const std::string& name : rec->names()) {
        const auto& names = set->names();
        const auto it = std::find(names.begin(), names.end(), name);
        if (it == names.end()) {
          return die(impasto::MakeError(impasto::ErrorCode::kParse,
                                        "sample '" + name + "' is not in the " + set_name + " set",
                                        path.string()));
        }
        truth_sub.push_back(truth[static_cast<size_t>(it - names.begin())]);
      }
      const std::string label = truth_sub.size() == truth.size()
                                    ? std::string("(true XYZ)")
                                    : "(true XYZ; " + std::to_string(truth_sub.size()) + " of " +
                                          std::to_string(truth.size()) + " samples)";
      PrintRow(set_name, label, "cs_" + method, Score(c, truth_sub, rec->spectra()), -1.0,
               "colour-science given the TRUE XYZ under A (flatters it)");
    }
  }
  return 0;
}
