// The estimator's report (EstimateResult::report_json, also stored in the archive header):
// what was modelled and why, what was declined and why, counts and stage timings.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "estimator/estimator.h"
#include "estimator/photometric.h"
#include "estimator/reflectance.h"
#include "estimator/refine.h"
#include "estimator/specular.h"
#include "imaging/stack.h"

namespace impasto::estimator {

class ReportBuilder {
 public:
  void SetSetup(const FlatFieldSetup& setup, const imaging::Stack& stack);
  void SetCounts(const PassCounts& counts, const SelectionParams& params);
  void SetSpecular(const SpecularFitResult& fit, int64_t candidates, int stride);
  void SetSpecularSkipped(const std::string& reason);
  void SetRefinement(const RefineCounts& counts);
  void SetRefinementSkipped(const std::string& reason);
  void SetModel(const ReflectanceModel& model, const std::string& camera, const std::string& camera_note,
                const std::string& illuminant, const std::string& basis_source);
  void SetOptions(const EstimatorOptions& options);
  void SetAssumptions(const std::vector<std::string>& a) { j_["assumptions"] = a; }
  void AddTiming(const std::string& name, double ms) { j_["timings_ms"][name] = ms; }
  std::string Json() const { return j_.dump(2); }

 private:
  nlohmann::json j_;
};

const char* SelectionName(Selection s);

}  // namespace impasto::estimator
