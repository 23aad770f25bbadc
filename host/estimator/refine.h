// Improvement (issue item 4): refine the normals of pixels whose highlight was dropped, by
// explaining that sample with the fitted Torrance-Sparrow lobe (render/reflection.h, eq. 10)
// instead of discarding it:  I′_j = ρ′ n·l_j + β D F G / cos θ_v, solved for n by a few
// fixed-point steps (subtract the lobe at the current n, least squares, repeat).
#pragma once

#include <cstdint>

#include "archive/archive.h"
#include "common/result.h"
#include "estimator/estimator.h"
#include "estimator/photometric.h"

namespace impasto::estimator {

struct RefineCounts {
  int64_t candidates = 0;  // valid pixels with a dropped highlight
  int64_t refined = 0;     // re-solved with the highlight explained
  double mean_change_deg = 0.0;
};

Result<RefineCounts> RefineWithSpecular(const FlatFieldSetup& setup, const SelectionParams& params,
                                        const ReflectanceStep& refl, const archive::SpecularLobe& lobe,
                                        int threads, archive::Archive& archive, Quality& quality);

}  // namespace impasto::estimator
