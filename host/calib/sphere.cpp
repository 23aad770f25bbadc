#include "calib/sphere.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace impasto::calib {
namespace {

using imaging::ImageF;

double Bilinear(const ImageF& im, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x));
  const int y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0;
  const double fy = y - y0;
  const double a = im.at(x0, y0), b = im.at(x0 + 1, y0);
  const double c = im.at(x0, y0 + 1), d = im.at(x0 + 1, y0 + 1);
  return (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c + fx * d);
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}


// Circle through points: algebraic fit (Kåsa 1976) as the start, then Gauss–Newton on the
// geometric distances ρ_i − r, which removes the algebraic fit's bias on noisy arcs.
SphereOutline FitCircle(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::MatrixXd a(pts.size(), 3);
  Eigen::VectorXd b(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    a.row(static_cast<long>(i)) << pts[i].x(), pts[i].y(), 1.0;
    b(static_cast<long>(i)) = -pts[i].squaredNorm();
  }
  const Eigen::Vector3d s = a.colPivHouseholderQr().solve(b);
  Eigen::Vector3d p(-0.5 * s(0), -0.5 * s(1), 0.0);
  p(2) = std::sqrt(std::max(0.0, p(0) * p(0) + p(1) * p(1) - s(2)));
  for (int it = 0; it < 10; ++it) {
    Eigen::MatrixXd j(pts.size(), 3);
    Eigen::VectorXd r(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) {
      const Eigen::Vector2d d = pts[i] - p.head<2>();
      const double rho = std::max(d.norm(), 1e-12);
      r(static_cast<long>(i)) = rho - p(2);
      j.row(static_cast<long>(i)) << -d.x() / rho, -d.y() / rho, -1.0;
    }
    const Eigen::Vector3d step = j.colPivHouseholderQr().solve(-r);
    p += step;
    if (step.norm() < 1e-9) break;
  }
  SphereOutline o;
  o.centre_px = p.head<2>();
  o.semi_major_px = o.semi_minor_px = p(2);
  return o;
}

SphereOutline FitEllipse(const std::vector<Eigen::Vector2d>& pts) {
  std::vector<cv::Point2f> cv_pts;
  for (const auto& q : pts) cv_pts.emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()));
  // Fitzgibbon's direct least-squares ellipse (OpenCV fitEllipseDirect): always an ellipse.
  const cv::RotatedRect rr = cv::fitEllipseDirect(cv_pts);
  SphereOutline o;
  o.centre_px = {rr.center.x, rr.center.y};
  const double w = 0.5 * rr.size.width, h = 0.5 * rr.size.height;
  const double ang = rr.angle * M_PI / 180.0;
  if (w >= h) {
    o.semi_major_px = w, o.semi_minor_px = h, o.major_angle_rad = ang;
  } else {
    o.semi_major_px = h, o.semi_minor_px = w, o.major_angle_rad = ang + 0.5 * M_PI;
  }
  return o;
}

// Signed radial distance of a point to the outline (exact for a circle).
double OutlineResidual(const SphereOutline& o, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = p - o.centre_px;
  const double c = std::cos(o.major_angle_rad), s = std::sin(o.major_angle_rad);
  const double u = c * d.x() + s * d.y(), v = -s * d.x() + c * d.y();
  const double rho = d.norm();
  if (rho < 1e-12) return -o.radius_px();
  const double cu = u / rho, sv = v / rho;
  const double edge = 1.0 / std::sqrt(cu * cu / (o.semi_major_px * o.semi_major_px) +
                                      sv * sv / (o.semi_minor_px * o.semi_minor_px));
  return rho - edge;
}

// Sub-pixel edge points of the silhouette, searched along rays from r_out inward to r_in.
// A mirror sphere resting on a lit card shows the card in its outer ring (normals tilted past
// 45° reflect downward), dimmed by the mirror's reflectance, and the dark booth inside: so
// the silhouette is the OUTERMOST strong drop, not the dark disc's edge.  Each ray's drop is
// located coarsely as the outermost peak of the inward difference reaching 15 % of the
// background level, then refined as the crossing of the midpoint between the levels within
// 1.5 px either side (for an edge blurred by the pixel's box filter the half-level crossing of the local
// step is the edge, whatever the step's height).  Rays without a clean drop are skipped.
std::vector<Eigen::Vector2d> EdgePoints(const ImageF& im, const Eigen::Vector2d& c, double r_in,
                                        double r_out) {
  std::vector<Eigen::Vector2d> pts;
  const int n = std::max(90, static_cast<int>(std::ceil(2.0 * M_PI * r_out)));
  constexpr double kStep = 0.25;
  const int samples = static_cast<int>((r_out - r_in) / kStep) + 1;
  if (samples < 12) return pts;
  std::vector<double> prof(static_cast<size_t>(samples)), diff(static_cast<size_t>(samples), 0.0);
  for (int k = 0; k < n; ++k) {
    const double t = 2.0 * M_PI * k / n;
    const Eigen::Vector2d dir(std::cos(t), std::sin(t));
    const Eigen::Vector2d far = c + (r_out + 2.0) * dir;
    if (far.x() < 0 || far.y() < 0 || far.x() >= im.width() - 1 || far.y() >= im.height() - 1) continue;
    if (r_in < 0.0) continue;
    auto at = [&](double rho) {
      const Eigen::Vector2d q = c + rho * dir;
      return Bilinear(im, q.x(), q.y());
    };
    for (int i = 0; i < samples; ++i) prof[static_cast<size_t>(i)] = at(r_out - i * kStep);
    double best = 0.0;
    for (int i = 2; i + 2 < samples; ++i) {  // drop over ±0.5 px, inward positive
      diff[static_cast<size_t>(i)] = prof[static_cast<size_t>(i - 2)] - prof[static_cast<size_t>(i + 2)];
      best = std::max(best, diff[static_cast<size_t>(i)]);
    }
    // "Strong" is measured against the background level at the ray's outer end, not the
    // ray's largest drop: a highlight inside the disc drops far more than the card-to-ring
    // step (the card dimmed by a mirror of reflectance ≈ 0.6 drops by ≈ 0.4 of its level).
    const double strong = std::max(0.02, 0.15 * prof[0]);
    if (!(best > strong)) continue;
    int peak = -1;
    for (int i = 3; i + 3 < samples && peak < 0; ++i) {
      const double d = diff[static_cast<size_t>(i)];
      if (d >= strong && d >= diff[static_cast<size_t>(i - 1)] && d >= diff[static_cast<size_t>(i + 1)]) peak = i;
    }
    if (peak < 0) continue;
    const double rho0 = r_out - peak * kStep;
    // Levels either side: the brightest just outside and the darkest just inside, so that a
    // rim darker than the ring further in (the mirror showing the card's contact shadow)
    // does not pull the half-level crossing outward.
    double outside = at(rho0 + 1.5), inside = at(rho0 - 1.5);
    for (double off = 0.5; off < 1.5; off += 0.25) {
      outside = std::max(outside, at(rho0 + off));
      inside = std::min(inside, at(rho0 - off));
    }
    if (!(outside - inside > 0.5 * strong)) continue;
    const double mid = 0.5 * (outside + inside);
    double prev_rho = rho0 + 1.5, prev = at(prev_rho);
    for (double rho = prev_rho - 0.05; rho >= rho0 - 1.5; rho -= 0.05) {
      const double v = at(rho);
      if (v < mid) {
        const double f = (prev - mid) / (prev - v);
        pts.push_back(c + (prev_rho - f * 0.05) * dir);
        break;
      }
      prev = v;
      prev_rho = rho;
    }
  }
  return pts;
}

// Robust outline fit.  Rays where a cast shadow adjoins the silhouette find the shadow's edge
// instead, a contiguous arc of outliers that a plain least-squares fit would follow, so:
// first keep the points whose distance from the guessed centre is within 3 robust sigmas
// (1.4826 MAD) of the median distance; then fit a circle and drop points beyond 3 robust
// sigmas of its residuals (at least 0.2 px), a few times; the ellipse, when wanted, is fitted
// last on the circle's inliers, with the same rejection.
std::vector<Eigen::Vector2d> KeepWithin(const std::vector<Eigen::Vector2d>& pts,
                                        const std::vector<double>& res, double min_sigma) {
  std::vector<double> abs_res;
  for (double r : res) abs_res.push_back(std::abs(r));
  const double sigma = std::max(min_sigma, 1.4826 * Median(abs_res));
  std::vector<Eigen::Vector2d> kept;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (std::abs(res[i]) <= 3.0 * sigma) kept.push_back(pts[i]);
  }
  return kept;
}

SphereOutline RobustFit(std::vector<Eigen::Vector2d> pts, bool ellipse, const Eigen::Vector2d& guess) {
  std::vector<double> rho;
  for (const auto& p : pts) rho.push_back((p - guess).norm());
  const double med = Median(rho);
  for (double& r : rho) r -= med;
  auto kept = KeepWithin(pts, rho, 0.5);
  if (kept.size() >= 12) pts = std::move(kept);
  auto refine = [&pts](SphereOutline o, bool as_ellipse, int passes) {
    for (int pass = 0; pass < passes; ++pass) {
      std::vector<double> res;
      for (const auto& p : pts) res.push_back(OutlineResidual(o, p));
      auto next = KeepWithin(pts, res, 0.2);
      if (next.size() < 12) break;
      const bool same = next.size() == pts.size();
      pts = std::move(next);
      o = as_ellipse ? FitEllipse(pts) : FitCircle(pts);
      if (same) break;
    }
    return o;
  };
  SphereOutline o = refine(FitCircle(pts), false, 5);
  if (ellipse) o = refine(FitEllipse(pts), true, 3);
  double sq = 0.0;
  for (const auto& p : pts) sq += std::pow(OutlineResidual(o, p), 2);
  o.fit_rms_px = std::sqrt(sq / static_cast<double>(pts.size()));
  o.edge_points = static_cast<int>(pts.size());
  return o;
}

}  // namespace

double RingMedian(const ImageF& im, double cx, double cy, double inner_r, double outer_r) {
  std::vector<double> v;
  const int x0 = std::max(0, static_cast<int>(cx - outer_r));
  const int x1 = std::min(im.width() - 1, static_cast<int>(cx + outer_r) + 1);
  const int y0 = std::max(0, static_cast<int>(cy - outer_r));
  const int y1 = std::min(im.height() - 1, static_cast<int>(cy + outer_r) + 1);
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double r = std::hypot(x - cx, y - cy);
      if (r >= inner_r && r < outer_r) v.push_back(im.at(x, y));
    }
  }
  return Median(std::move(v));
}

imaging::ImageF Luminance(const imaging::ImageU16& frame, double white_level) {
  ImageF out(frame.width(), frame.height(), 1);
  const int ch = frame.channels();
  const double scale = 1.0 / (white_level * ch);
  for (int y = 0; y < frame.height(); ++y) {
    const uint16_t* row = frame.row(y);
    for (int x = 0; x < frame.width(); ++x) {
      double s = 0.0;
      for (int c = 0; c < ch; ++c) s += row[x * ch + c];
      out.at(x, y) = static_cast<float>(s * scale);
    }
  }
  return out;
}

Result<std::vector<SphereOutline>> DetectSpheres(const ImageF& im, bool fit_ellipse,
                                                 const SphereDetectOptions& options,
                                                 const std::string& frame) {
  if (im.channels() != 1 || im.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "expected a one-channel luminance image", frame);
  }
  const double max_r = options.max_radius_px > 0.0
                           ? options.max_radius_px
                           : 0.25 * std::min(im.width(), im.height());
  cv::Mat lum(im.height(), im.width(), CV_32F, const_cast<float*>(im.data()));
  double lo = 0.0, hi = 0.0;
  cv::minMaxLoc(lum, &lo, &hi);
  if (!(hi > lo)) {
    return MakeError(ErrorCode::kNotFound, "no mirror sphere found: the frame is uniform", frame);
  }
  cv::Mat u8;
  lum.convertTo(u8, CV_8U, 255.0 / (hi - lo), -255.0 * lo / (hi - lo));
  cv::Mat dark;
  // Otsu's threshold splits the dark discs from the lit background; opening removes specks.
  cv::threshold(u8, dark, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU);
  cv::morphologyEx(dark, dark, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(dark, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);

  std::vector<SphereOutline> found;
  for (const auto& contour : contours) {
    const cv::Rect box = cv::boundingRect(contour);
    if (box.x <= 1 || box.y <= 1 || box.x + box.width >= im.width() - 1 ||
        box.y + box.height >= im.height() - 1) {
      continue;  // touches the border: cannot be a whole sphere
    }
    cv::Point2f cc;
    float cr = 0.0f;
    cv::minEnclosingCircle(contour, cc, cr);
    if (cr < options.min_radius_px || cr > max_r) continue;
    std::vector<cv::Point> hull;
    cv::convexHull(contour, hull);
    if (cv::contourArea(hull) / (M_PI * cr * cr) < options.min_circularity) continue;
    // Two rounds: the second samples the edge around the refined circle.
    SphereOutline o;
    o.centre_px = {cc.x, cc.y};
    o.semi_major_px = o.semi_minor_px = cr;
    bool ok = true;
    for (int round = 0; round < 2 && ok; ++round) {
      // First round: the blob may be the dark inner disc only (radius ≈ 0.7 R), so search
      // out to 1.6 times it; second round: around the fitted silhouette.
      const double r0 = o.radius_px();
      auto pts = round == 0 ? EdgePoints(im, o.centre_px, 0.5 * r0, 1.6 * r0 + 3.0)
                            : EdgePoints(im, o.centre_px, 0.8 * r0, 1.15 * r0 + 3.0);
      if (pts.size() < 24) {
        ok = false;
        break;
      }
      o = RobustFit(std::move(pts), fit_ellipse, o.centre_px);
      ok = std::isfinite(o.radius_px()) && o.radius_px() > 0.0;
    }
    if (ok && o.fit_rms_px < 0.1 * o.radius_px()) found.push_back(o);
  }
  if (found.empty()) {
    return MakeError(ErrorCode::kNotFound,
                     "no mirror sphere found (looked for a round dark disc of radius " +
                         std::to_string(static_cast<int>(options.min_radius_px)) + "-" +
                         std::to_string(static_cast<int>(max_r)) +
                         " px on a lit background)",
                     frame);
  }
  std::sort(found.begin(), found.end(), [](const SphereOutline& a, const SphereOutline& b) {
    const double band = 0.5 * std::min(a.radius_px(), b.radius_px());
    if (std::abs(a.centre_px.y() - b.centre_px.y()) > band) return a.centre_px.y() < b.centre_px.y();
    return a.centre_px.x() < b.centre_px.x();
  });
  return found;
}

}  // namespace impasto::calib
