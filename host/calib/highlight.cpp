// The lamp's highlight on a mirror sphere, located to a few hundredths of a pixel.
//
// A lamp seen in a chrome ball is a spot about a pixel wide, hundreds of times brighter than
// the white level: a clipped plateau a few pixels across with an unclipped skirt where the
// lens's blur falls off.  The plateau's centroid locks to the pixel grid (the clipped edge is
// sharp, so the pixel samples do not represent it; 0.03 px on the simulator's 100 px balls,
// 0.3 px without blur), and a position fit turns 0.03 px into about 1 % at a lamp 1 m away.
// The skirt is not clipped: there the spot's log is close to a quadratic in x, y (a blurred
// spot is close to a Gaussian: Caruana's log-parabola fit of a Gaussian peak), and the
// quadratic's stationary point is the spot's centre of symmetry.  The lamp's image is
// symmetric about the image of its centre to about 0.002 px (calibration_highlight_test),
// so fitting a symmetric model to it is unbiased whatever the blur's exact shape.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/sphere.h"

namespace impasto::calib {
namespace {

using imaging::ImageF;

struct SkirtFit {
  bool ok = false;
  Eigen::Vector2d centre_px{0.0, 0.0};
  int pixels = 0;
};

double Bilinear(const ImageF& im, double x, double y) {
  const int x0 = std::clamp(static_cast<int>(std::floor(x)), 0, im.width() - 2);
  const int y0 = std::clamp(static_cast<int>(std::floor(y)), 0, im.height() - 2);
  const double fx = x - x0, fy = y - y0;
  return (1 - fy) * ((1 - fx) * im.at(x0, y0) + fx * im.at(x0 + 1, y0)) +
         fy * ((1 - fx) * im.at(x0, y0 + 1) + fx * im.at(x0 + 1, y0 + 1));
}

double MedianOf(std::vector<double> v) {
  auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

struct SkirtPixel {
  double u, w, v;  // offset from the centroid (px), excess over the disc level
};

// Weighted least squares of ln v = a + b u + c w + d u² + e u w + f w²; weights v: the
// variance of ln v is var(v)/v², and var(v) ∝ v for shot noise.  Returns false when rank
// deficient.
bool FitLogQuadratic(const std::vector<SkirtPixel>& px, Eigen::Matrix<double, 6, 1>* p) {
  Eigen::MatrixXd a(static_cast<long>(px.size()), 6);
  Eigen::VectorXd b(static_cast<long>(px.size()));
  for (size_t i = 0; i < px.size(); ++i) {
    const SkirtPixel& q = px[i];
    const double sw = std::sqrt(q.v);
    a.row(static_cast<long>(i)) << sw, sw * q.u, sw * q.w, sw * q.u * q.u, sw * q.u * q.w,
        sw * q.w * q.w;
    b(static_cast<long>(i)) = sw * std::log(q.v);
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < 6) return false;
  *p = qr.solve(b);
  return p->allFinite();
}

double LogModel(const Eigen::Matrix<double, 6, 1>& p, double u, double w) {
  return p(0) + p(1) * u + p(2) * w + p(3) * u * u + p(4) * u * w + p(5) * w * w;
}

// The skirt fit.  Pixels: in the box [x0, x1] × [y0, y1] and within r of the sphere's
// centre, with an excess v over the disc level between 1 % and 90 % of the unclipped range
// (the top 10 % kept clear of clipped channels and of a sensor's knee; below 1 % noise
// dominates the log), and brighter one pixel further toward the centroid than at the pixel
// (a spot's skirt falls away from it; the card seen in the mirror's rim, or another
// reflection in the box, does not).  Then the log-quadratic, refitted without pixels whose
// log residual exceeds 3 robust sigmas (1.4826 MAD, at least 0.03), up to 4 times.  The
// centre solves ∇ = 0: [2d e; e 2f] (u, w)ᵀ = −(b, c)ᵀ, which needs a peak (negative
// definite).  Refused (ok = false) with fewer than 12 pixels, a flat or saddle-shaped fit,
// or a centre more than 1.5 px from the centroid: then the centroid stands.
SkirtFit FitSkirt(const ImageF& im, const Eigen::Vector2d& centroid, const Eigen::Vector2d& c,
                  double r, double disc, int x0, int y0, int x1, int y1, double clip_luminance) {
  SkirtFit out;
  const double top = 0.9 * (clip_luminance - disc);
  const double bottom = 0.01 * (clip_luminance - disc);
  if (!(top > bottom) || !(bottom > 0.0)) return out;
  std::vector<SkirtPixel> px;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      if (std::hypot(x - c.x(), y - c.y()) >= r) continue;
      const double v = im.at(x, y) - disc;
      if (!(v > bottom && v < top)) continue;
      const Eigen::Vector2d d = centroid - Eigen::Vector2d(x, y);
      if (d.norm() > 1.0) {
        const Eigen::Vector2d q = Eigen::Vector2d(x, y) + d.normalized();
        if (!(Bilinear(im, q.x(), q.y()) - disc > v)) continue;
      }
      px.push_back({x - centroid.x(), y - centroid.y(), v});
    }
  }
  Eigen::Matrix<double, 6, 1> p;
  for (int pass = 0; pass < 4; ++pass) {
    if (px.size() < 12 || !FitLogQuadratic(px, &p)) return out;
    std::vector<double> res;
    for (const SkirtPixel& q : px) res.push_back(std::abs(std::log(q.v) - LogModel(p, q.u, q.w)));
    const double limit = 3.0 * std::max(0.03, 1.4826 * MedianOf(res));
    std::vector<SkirtPixel> kept;
    for (size_t i = 0; i < px.size(); ++i) {
      if (res[i] <= limit) kept.push_back(px[i]);
    }
    if (kept.size() == px.size()) break;
    px = std::move(kept);
    if (pass == 3 && (px.size() < 12 || !FitLogQuadratic(px, &p))) return out;
  }
  Eigen::Matrix2d hess;
  hess << 2.0 * p(3), p(4), p(4), 2.0 * p(5);
  if (!(hess(0, 0) < 0.0 && hess.determinant() > 0.0)) return out;
  const Eigen::Vector2d step = hess.ldlt().solve(-Eigen::Vector2d(p(1), p(2)));
  if (!step.allFinite() || step.norm() > 1.5) return out;
  out.ok = true;
  out.centre_px = centroid + step;
  out.pixels = static_cast<int>(px.size());
  return out;
}

}  // namespace

double ClipLuminance(const imaging::ImageU16& frame, double white_level) {
  const int ch = frame.channels();
  const double scale = 1.0 / (white_level * ch);
  double lowest = 1.0;
  for (int y = 0; y < frame.height(); ++y) {
    const uint16_t* row = frame.row(y);
    for (int x = 0; x < frame.width(); ++x) {
      bool clipped = false;
      double s = 0.0;
      for (int k = 0; k < ch; ++k) {
        clipped |= row[x * ch + k] >= white_level;
        s += row[x * ch + k];
      }
      if (clipped) lowest = std::min(lowest, s * scale);
    }
  }
  return lowest;
}

Result<Highlight> FindHighlight(const ImageF& im, const SphereOutline& sphere,
                                const SphereDetectOptions& options, const std::string& frame,
                                int sphere_index, double clip_luminance) {
  const std::string where = frame + " (sphere " + std::to_string(sphere_index + 1) + ")";
  // Lamps are above the canvas, so their images lie where the normal tilts less than 45°
  // from the view (ρ < R sin 45° ≈ 0.71 R, a little more in perspective): searching within
  // 0.75 R keeps out most of the outer ring, which shows the lit card.
  const double r = 0.75 * sphere.radius_px();
  const Eigen::Vector2d c = sphere.centre_px;
  const double disc = RingMedian(im, c.x(), c.y(), 0.0, 0.6 * sphere.radius_px());
  const double outside = RingMedian(im, c.x(), c.y(), 1.2 * sphere.radius_px() + 2.0,
                                    1.4 * sphere.radius_px() + 4.0);
  const int x0 = std::max(0, static_cast<int>(c.x() - r)), x1 = std::min(im.width() - 1, static_cast<int>(c.x() + r) + 1);
  const int y0 = std::max(0, static_cast<int>(c.y() - r)), y1 = std::min(im.height() - 1, static_cast<int>(c.y() + r) + 1);
  double peak = -1.0;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      if (std::hypot(x - c.x(), y - c.y()) < r) peak = std::max(peak, static_cast<double>(im.at(x, y)));
    }
  }
  const double excess = peak - disc;
  // A lamp seen in the mirror outshines the card it lights; the mirror's outer ring shows that
  // card dimmed by the mirror's reflectance, so nothing at or below the card's level counts.
  if (!(excess > options.min_highlight_contrast * std::max(outside - disc, 0.02)) ||
      !(peak > outside)) {
    return MakeError(ErrorCode::kNotFound,
                     "no highlight on the sphere: is the lamp on, and is the sphere a mirror?",
                     where);
  }
  // Blobs above half the peak excess, merged when within a pixel of each other.
  const double half = std::max(disc + 0.5 * excess, outside);
  cv::Mat mask = cv::Mat::zeros(y1 - y0 + 1, x1 - x0 + 1, CV_8U);
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      if (std::hypot(x - c.x(), y - c.y()) < r && im.at(x, y) > half) mask.at<uint8_t>(y - y0, x - x0) = 255;
    }
  }
  cv::dilate(mask, mask, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8) - 1;
  if (n > 1) {
    std::vector<std::pair<double, Eigen::Vector2d>> blobs;  // (peak excess, position)
    for (int k = 1; k <= n; ++k) {
      double best = -1.0;
      Eigen::Vector2d at(0.0, 0.0);
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          if (labels.at<int>(y - y0, x - x0) == k && im.at(x, y) - disc > best) {
            best = im.at(x, y) - disc;
            at = {x, y};
          }
        }
      }
      blobs.emplace_back(best, at);
    }
    std::sort(blobs.begin(), blobs.end(), [](auto& a, auto& b) { return a.first > b.first; });
    if (blobs[1].first >= options.second_highlight_fraction * blobs[0].first) {
      char msg[200];
      std::snprintf(msg, sizeof msg,
                    "two highlights on the sphere, at (%.0f, %.0f) and (%.0f, %.0f) px: a second "
                    "lamp or a reflection is lit",
                    blobs[0].second.x(), blobs[0].second.y(), blobs[1].second.x(),
                    blobs[1].second.y());
      return MakeError(ErrorCode::kInvalidArgument, msg, where);
    }
  }
  // Weighted centroid of the main blob (the start, and the fallback, of the skirt fit): weights are the luminance above the disc's own level
  // (not above a threshold: cutting at a floor pulls the centroid of a spot a few pixels wide
  // toward its brightest pixel, the "pixel locking" of thresholded centroids), inside the
  // blob's box grown by 2 px so its skirt counts and other parts of the disc do not.
  int main_label = 1;
  for (int k = 2; k <= n; ++k) {
    if (stats.at<int>(k, cv::CC_STAT_AREA) > stats.at<int>(main_label, cv::CC_STAT_AREA)) main_label = k;
  }
  const int bx0 = std::max(x0, x0 + stats.at<int>(main_label, cv::CC_STAT_LEFT) - 2);
  const int by0 = std::max(y0, y0 + stats.at<int>(main_label, cv::CC_STAT_TOP) - 2);
  const int bx1 = std::min(x1, bx0 + stats.at<int>(main_label, cv::CC_STAT_WIDTH) + 4);
  const int by1 = std::min(y1, by0 + stats.at<int>(main_label, cv::CC_STAT_HEIGHT) + 4);
  const double floor = disc;
  double sw = 0.0, sx = 0.0, sy = 0.0;
  Highlight h;
  for (int y = by0; y <= by1; ++y) {
    for (int x = bx0; x <= bx1; ++x) {
      if (std::hypot(x - c.x(), y - c.y()) >= r) continue;
      const double w = im.at(x, y) - floor;
      if (w <= 0.0) continue;
      sw += w, sx += w * x, sy += w * y;
      if (im.at(x, y) > half) ++h.pixels;
    }
  }
  h.centroid_px = {sx / sw, sy / sw};
  h.centre_px = h.centroid_px;
  h.peak = peak;
  // The skirt: grown 3 px beyond the centroid's box, where a blurred spot's tail lies.
  const SkirtFit fit = FitSkirt(im, h.centroid_px, c, r, disc,
                                std::max(bx0 - 3, x0), std::max(by0 - 3, y0),
                                std::min(bx1 + 3, x1), std::min(by1 + 3, y1), clip_luminance);
  if (fit.ok) {
    h.centre_px = fit.centre_px;
    h.fitted = true;
    h.fit_pixels = fit.pixels;
  }
  return h;
}

}  // namespace impasto::calib
