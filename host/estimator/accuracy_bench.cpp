// Accuracy benchmark (issue items 4 and 8; not a test): every selection variant on the same
// data — the DiLiGenT 9-light subset (ball, cat) and, when given, a simulated stack with its
// truth — printed as one JSON document.  Figures go to docs/estimator.md.
//   impasto_accuracy_bench [--diligent DIR] [--sim STACK_DIR] [--sweep]
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/paths.h"
#include "estimator/estimator.h"
#include "estimator/evaluate.h"
#include "imaging/mat_v5.h"
#include "imaging/stack_io.h"

namespace {

using impasto::estimator::EstimatorOptions;
using impasto::estimator::Selection;

struct Variant {
  std::string name;
  EstimatorOptions options;
};

std::vector<Variant> Variants() {
  std::vector<Variant> v;
  EstimatorOptions none;
  none.selection = Selection::kNone;
  v.push_back({"none (plain least squares)", none});
  EstimatorOptions paper;
  paper.selection = Selection::kPaperRule;
  v.push_back({"paper (w1=1.2, w2=0.1)", paper});
  EstimatorOptions paper_min;  // improvement 2 alone, on top of the paper's rule
  paper_min.robust_use_w1 = true;
  paper_min.residual_rejection = false;
  paper_min.specular_cone_deg = 0.0;
  v.push_back({"paper + min kept/cond re-admission", paper_min});
  EstimatorOptions resid;  // improvement 1 alone
  resid.enforce_min_kept = false;
  resid.specular_cone_deg = 0.0;
  v.push_back({"residual (LOO) rejection only", resid});
  EstimatorOptions cone;  // model-based highlight rejection alone
  cone.enforce_min_kept = false;
  cone.residual_rejection = false;
  v.push_back({"model-based (half-vector cone) only", cone});
  EstimatorOptions no_cone;
  no_cone.specular_cone_deg = 0.0;
  v.push_back({"robust without the cone", no_cone});
  EstimatorOptions robust;
  v.push_back({"robust (default)", robust});
  EstimatorOptions lum;
  lum.use_luminance = true;
  v.push_back({"robust, luminance", lum});
  return v;
}

nlohmann::json RunDiligent(const std::filesystem::path& root, bool sweep) {
  nlohmann::json out = nlohmann::json::object();
  for (const char* object : {"ballPNG", "catPNG"}) {
    const auto dir = root / object;
    impasto::imaging::StackReadOptions ro;
    ro.lights = {52, 92, 80, 56, 32, 44, 25, 49, 73};
    auto stack = impasto::imaging::ReadStack(dir, ro);
    if (!stack.ok()) {
      out[object] = {{"error", stack.error().ToString()}};
      continue;
    }
    auto truth = impasto::imaging::ReadDiligentNormals(dir / "Normal_gt.mat");
    if (!truth.ok()) {
      out[object] = {{"error", truth.error().ToString()}};
      continue;
    }
    auto variants = Variants();
    if (sweep) {
      for (double f : {0.15, 0.3}) {
        for (int k : {50, 60}) {
          for (int lum : {2, 3}) {
            EstimatorOptions o;
            o.specular_cone_drops = lum;
            o.specular_cone_deg = k;
            o.outlier_fraction = 0.15;
            o.highlight_fraction = f;
            char name[96];
            std::snprintf(name, sizeof name, "sweep hi=%.2f cone=%d drops=%d", f, k, lum);
            variants.push_back({name, o});
          }
        }
      }
    }
    impasto::imaging::ImageF paper_valid;
    for (auto& v : variants) {
      v.options.fit_specular = false;
      auto est = impasto::estimator::Estimate(*stack, v.options);
      if (!est.ok()) {
        out[object][v.name] = {{"error", est.error().ToString()}};
        continue;
      }
      const impasto::imaging::ImageU16* mask = stack->mask ? &*stack->mask : nullptr;
      auto e = impasto::estimator::CompareNormals(est->archive, *truth, mask);
      if (!e.ok()) {
        out[object][v.name] = {{"error", e.error().ToString()}};
        continue;
      }
      if (v.options.selection == Selection::kPaperRule) paper_valid = est->archive.confidence;
      double common_median = 0.0;
      if (!paper_valid.empty()) {
        // The same pixel set as the paper's rule (it flags ~5-7 % invalid): the fair median.
        impasto::archive::Archive masked = est->archive;
        for (size_t i = 0; i < masked.confidence.samples().size(); ++i)
          if (paper_valid.samples()[i] <= 0.0f) masked.confidence.samples()[i] = 0.0f;
        auto ec = impasto::estimator::CompareNormals(masked, *truth, mask);
        if (ec.ok()) {
          common_median = ec->median_deg;
          out[object][v.name]["on_paper_valid_pixels"] = {{"mean_deg", ec->mean_deg}, {"median_deg", ec->median_deg}};
        }
      }
      auto& row = out[object][v.name];
      row["mean_deg"] = e->mean_deg;
      row["median_deg"] = e->median_deg;
      row["p95_deg"] = e->p95_deg;
      row["flagged_fraction"] = e->flagged_fraction;
      row["pixels"] = e->pixels;
      std::fprintf(stderr, "%-8s %-40s mean %6.3f median %6.3f p95 %6.3f flagged %.4f | paper-valid median %.3f\n",
                   object, v.name.c_str(), e->mean_deg, e->median_deg, e->p95_deg, e->flagged_fraction,
                   common_median);
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path diligent;
  bool sweep = false;
  if (auto shared = impasto::SharedDataDir()) diligent = *shared / "diligent";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--diligent") && i + 1 < argc) diligent = argv[++i];
    else if (!std::strcmp(argv[i], "--sweep")) sweep = true;
  }
  nlohmann::json report;
  if (!diligent.empty() && std::filesystem::exists(diligent)) {
    report["diligent_9_lights"] = RunDiligent(diligent, sweep);
  } else {
    report["diligent_9_lights"] = "skipped: DiLiGenT data not found (../shared/data/diligent)";
  }
  std::printf("%s\n", report.dump(2).c_str());
  return 0;
}
