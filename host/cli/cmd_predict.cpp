// `impasto predict STACK --fit 52,92,... --out DIR` — reconstruct from the listed lights only
// and write, for every other light, the predicted image under the captured frame's own file
// name, in the stack's own encoding and format, so anyone can compare prediction with
// capture (docs/renderer.md names the camera assumed for stacks without spectral data).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <set>
#include <string>

#include "cli/command.h"
#include "estimator/estimator.h"
#include "imaging/stack_io.h"
#include "render/predict.h"

namespace impasto::cli {

namespace {

struct PredictArgs {
  std::string stack;
  std::string fit;
  std::string out;
  std::string camera;
};

Status RunPredict(const PredictArgs& a) {
  IMPASTO_ASSIGN_OR_RETURN(const std::vector<int> fit, imaging::ParseLightList(a.fit));
  IMPASTO_ASSIGN_OR_RETURN(const imaging::Stack all, imaging::ReadStack(a.stack));
  const std::set<int> fit_set(fit.begin(), fit.end());
  if (fit_set.size() >= all.frames.size()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "--fit uses every light of the stack: nothing is left to predict", "--fit");
  }
  // The fitting stack: the listed frames (and their white frames), in the order given.
  imaging::Stack sub = all;
  sub.frames.clear();
  sub.white.clear();
  for (int i : fit) {
    if (i < 1 || i > static_cast<int>(all.frames.size())) {
      return MakeError(ErrorCode::kOutOfRange,
                       "light " + std::to_string(i) + " is not in 1.." +
                           std::to_string(all.frames.size()),
                       "--fit");
    }
    sub.frames.push_back(all.frames[static_cast<size_t>(i - 1)]);
    if (!all.white.empty()) sub.white.push_back(all.white[static_cast<size_t>(i - 1)]);
  }
  estimator::EstimatorOptions options;
  options.camera = a.camera;
  IMPASTO_ASSIGN_OR_RETURN(const estimator::EstimateResult est, estimator::Estimate(sub, options));
  // Render everything before the first file is written: a failure leaves no partial set.
  std::vector<std::pair<size_t, imaging::ImageU16>> predicted;
  for (size_t j = 0; j < all.frames.size(); ++j) {
    if (fit_set.count(static_cast<int>(j + 1))) continue;
    IMPASTO_ASSIGN_OR_RETURN(imaging::ImageU16 img, render::PredictFrame(est.archive, all, j));
    predicted.emplace_back(j, std::move(img));
  }
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create: " + ec.message(), a.out);
  for (const auto& [j, img] : predicted) {
    IMPASTO_RETURN_IF_ERROR(render::WritePredictedFrame(img, all, j, a.out));
  }
  std::printf("predicted %zu held-out frames into %s (camera %s, lamp SPD %s, lobe %s)\n",
              predicted.size(), a.out.c_str(), est.archive.camera.c_str(),
              est.archive.capture_illuminant.c_str(),
              est.archive.specular.present ? "fitted" : "absent");
  return OkStatus();
}

}  // namespace

void Register_predict(CLI::App& app, CommandContext& ctx) {
  auto args = std::make_shared<PredictArgs>();
  auto* sub = app.add_subcommand(
      "predict", "Reconstruct from some lights and predict the others' images (held-out test)");
  sub->add_option("stack", args->stack, "stack: manifest, DiLiGenT folder or RTI .lp")->required();
  sub->add_option("--fit", args->fit, "1-based lights to reconstruct from, e.g. 52,92,80")
      ->required();
  sub->add_option("-o,--out", args->out, "directory for the predicted frames")->required();
  sub->add_option("--camera", args->camera,
                  "camera sensitivities to assume when the stack has none (default: " +
                      std::string(spectral::kDefaultCamera) + ")");
  sub->callback([args, &ctx] {
    const Status s = RunPredict(*args);
    if (!s.ok()) {
      ReportError(ctx, "predict", s.error());
      return;
    }
    ctx.exit_code = 0;
  });
}

}  // namespace impasto::cli
