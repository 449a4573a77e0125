#include "pipeline/calib/image_target.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <vector>

namespace semmap::calib {
namespace {

enum PixelClass : std::uint8_t { kForeground = 0, kBackground = 1, kSurround = 2, kOther = 3 };

cv::Vec3f toLab(const Bgr& c) {
  cv::Mat3f px(1, 1, cv::Vec3f(c.b / 255.0f, c.g / 255.0f, c.r / 255.0f));
  cv::Mat3f lab;
  cv::cvtColor(px, lab, cv::COLOR_BGR2Lab);
  return lab(0, 0);
}

/// Per pixel: the nearest target colour within the tolerance, else kOther.
cv::Mat1b classifyColours(const cv::Mat& image_bgr, const TargetSpec& spec, const ImageTargetOptions& o) {
  cv::Mat3f bgr, lab;
  image_bgr.convertTo(bgr, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(bgr, lab, cv::COLOR_BGR2Lab);
  const cv::Vec3f refs[3] = {toLab(spec.foreground_colour), toLab(spec.background_colour), toLab(spec.surround_colour)};
  const float wl = static_cast<float>(o.lightness_weight);
  const float tol2 = static_cast<float>(o.colour_tolerance * o.colour_tolerance);
  cv::Mat1b cls(lab.size(), kOther);
  for (int v = 0; v < lab.rows; ++v) {
    const cv::Vec3f* row = lab.ptr<cv::Vec3f>(v);
    std::uint8_t* out = cls.ptr<std::uint8_t>(v);
    for (int u = 0; u < lab.cols; ++u) {
      float best = tol2;
      for (int k = 0; k < 3; ++k) {
        const float dl = wl * (row[u][0] - refs[k][0]), da = row[u][1] - refs[k][1], db = row[u][2] - refs[k][2];
        const float d2 = dl * dl + da * da + db * db;
        if (d2 < best) {
          best = d2;
          out[u] = static_cast<std::uint8_t>(k);
        }
      }
    }
  }
  return cls;
}

/// The largest external contour of a binary mask.
std::vector<cv::Point> outerContour(const cv::Mat1b& mask) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::vector<cv::Point> best;
  double best_area = -1.0;
  for (auto& c : contours) {
    const double a = cv::contourArea(c);
    if (a > best_area) best_area = a, best = c;
  }
  return best;
}

std::optional<std::vector<cv::Point2f>> quadrilateral(const std::vector<cv::Point>& contour, double eps_fraction) {
  if (contour.size() < 8) return std::nullopt;
  std::vector<cv::Point> poly;
  cv::approxPolyDP(contour, poly, eps_fraction * cv::arcLength(contour, true), true);
  if (poly.size() != 4 || !cv::isContourConvex(poly)) return std::nullopt;
  std::vector<cv::Point2f> q;
  for (const auto& p : poly) q.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  return q;
}

struct Region {
  cv::Mat1b mask;
  std::vector<cv::Point2f> quad;  // polygon vertices, contour order
};

/// The foreground: a quadrilateral component of the foreground colour mostly ringed by the
/// background colour. Largest such component wins.
std::optional<Region> findForeground(const cv::Mat1b& cls, const ImageTargetOptions& o, std::string* why) {
  cv::Mat1b fg = (cls == kForeground);
  cv::morphologyEx(fg, fg, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(fg, labels, stats, centroids, 8, CV_32S);
  std::vector<int> order;
  for (int i = 1; i < n; ++i)
    if (stats.at<int>(i, cv::CC_STAT_AREA) >= o.min_foreground_area_px) order.push_back(i);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return stats.at<int>(a, cv::CC_STAT_AREA) > stats.at<int>(b, cv::CC_STAT_AREA); });
  *why = order.empty() ? "no region of the foreground colour (" + std::to_string(o.min_foreground_area_px) + " px² or more)"
                       : "no foreground-coloured quadrilateral surrounded by the background colour";
  for (int id : order) {
    Region r;
    r.mask = (labels == id);
    const auto quad = quadrilateral(outerContour(r.mask), o.polygon_epsilon_fraction);
    if (!quad) continue;
    const int k = std::max(3, static_cast<int>(0.15 * std::sqrt(double(stats.at<int>(id, cv::CC_STAT_AREA)))) | 1);
    cv::Mat1b grown;
    cv::dilate(r.mask, grown, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
    const cv::Mat1b band = grown & ~r.mask;
    const double band_px = cv::countNonZero(band);
    const double bg_px = cv::countNonZero(band & (cls == kBackground));
    if (band_px == 0 || bg_px / band_px < o.min_surround_fraction) continue;
    r.quad = *quad;
    return r;
  }
  return std::nullopt;
}

/// The background: the background-coloured region that holds the foreground, filled.
std::optional<Region> findBackground(const cv::Mat1b& cls, const Region& fg, const ImageTargetOptions& o,
                                     std::string* why) {
  cv::Mat1b bg = (cls == kBackground) | fg.mask;
  cv::morphologyEx(bg, bg, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  cv::Mat labels;
  cv::connectedComponents(bg, labels, 8, CV_32S);
  cv::Point seed(-1, -1);
  for (int v = 0; v < fg.mask.rows && seed.x < 0; ++v)
    for (int u = 0; u < fg.mask.cols; ++u)
      if (fg.mask(v, u) && labels.at<int>(v, u) > 0) {
        seed = {u, v};
        break;
      }
  if (seed.x < 0) {
    *why = "the foreground region is not inside a background-coloured region";
    return std::nullopt;
  }
  Region r;
  r.mask = (labels == labels.at<int>(seed));
  const std::vector<cv::Point> contour = outerContour(r.mask);
  const auto quad = quadrilateral(contour, o.polygon_epsilon_fraction);
  if (!quad) {
    *why = "the background region's outline is not a quadrilateral (target partly out of view, or something of "
           "the background colour touches it)";
    return std::nullopt;
  }
  for (const auto& p : fg.quad)
    if (cv::pointPolygonTest(*quad, p, false) <= 0) {
      *why = "the foreground quadrilateral is not inside the background quadrilateral";
      return std::nullopt;
    }
  r.quad = *quad;
  return r;
}

cv::Vec3f bilinear(const cv::Mat3f& img, double u, double v) {
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= img.cols || v0 + 1 >= img.rows) return cv::Vec3f(NAN, NAN, NAN);
  const float a = static_cast<float>(u - u0), b = static_cast<float>(v - v0);
  return (1 - a) * (1 - b) * img(v0, u0) + a * (1 - b) * img(v0, u0 + 1) + (1 - a) * b * img(v0 + 1, u0) +
         a * b * img(v0 + 1, u0 + 1);
}

struct Line2d {
  Eigen::Vector2d point, dir;  // in undistorted pixels
  double rms_px = 0.0;
  int samples = 0;
};

/// Undistorted pixel = K · undistorted normalised coordinates.
Eigen::Vector2d undistortedPixel(const CameraModel& cam, const Eigen::Vector2d& uv) {
  const Eigen::Vector2d n = undistortPixel(cam, uv);
  return {cam.K(0, 0) * n.x() + cam.K(0, 1) * n.y() + cam.K(0, 2), cam.K(1, 1) * n.y() + cam.K(1, 2)};
}

Eigen::Vector2d normalisedOfUndistorted(const CameraModel& cam, const Eigen::Vector2d& p) {
  const double y = (p.y() - cam.K(1, 2)) / cam.K(1, 1);
  return {(p.x() - cam.K(0, 2) - cam.K(0, 1) * y) / cam.K(0, 0), y};
}

/// Total-least-squares line with one round of MAD-based outlier rejection.
std::optional<Line2d> fitLine(std::vector<Eigen::Vector2d> pts) {
  for (int round = 0; round < 2; ++round) {
    if (pts.size() < 5) return std::nullopt;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& p : pts) mean += p;
    mean /= static_cast<double>(pts.size());
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    Line2d line{mean, eig.eigenvectors().col(1), 0.0, static_cast<int>(pts.size())};
    const Eigen::Vector2d normal = eig.eigenvectors().col(0);
    std::vector<double> dist;
    for (const auto& p : pts) dist.push_back(std::abs(normal.dot(p - mean)));
    double ss = 0.0;
    for (double d : dist) ss += d * d;
    line.rms_px = std::sqrt(ss / dist.size());
    if (round == 1) return line;
    std::vector<double> sorted = dist;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = std::max(3.0 * 1.4826 * sorted[sorted.size() / 2], 0.3);
    std::vector<Eigen::Vector2d> kept;
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (dist[i] <= limit) kept.push_back(pts[i]);
    pts.swap(kept);
  }
  return std::nullopt;
}

/// Sub-pixel samples of the side a→b whose inside is towards `inside_point`, located where the
/// colour crosses halfway between the inside and outside colours.
std::vector<Eigen::Vector2d> edgeSamples(const cv::Mat3f& img, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                         const Eigen::Vector2d& inside_point, const ImageTargetOptions& o) {
  const Eigen::Vector2d along = (b - a).normalized();
  Eigen::Vector2d out_n(-along.y(), along.x());
  if (out_n.dot(inside_point - a) > 0) out_n = -out_n;
  const double length = (b - a).norm();
  const double half = std::min(o.profile_half_length_px, 0.2 * length);
  const double reach = half + 2.0;
  std::vector<double> ts;
  for (double s = o.corner_exclusion_fraction * length + reach; s <= (1.0 - o.corner_exclusion_fraction) * length - reach;
       s += o.profile_spacing_px)
    ts.push_back(s);
  // The two sides' colours: medians over the profiles' far ends.
  std::vector<float> in_c[3], out_c[3];
  for (double s : ts) {
    const Eigen::Vector2d c = a + s * along;
    const cv::Vec3f ci = bilinear(img, c.x() - reach * out_n.x(), c.y() - reach * out_n.y());
    const cv::Vec3f co = bilinear(img, c.x() + reach * out_n.x(), c.y() + reach * out_n.y());
    if (std::isnan(ci[0]) || std::isnan(co[0])) continue;
    for (int k = 0; k < 3; ++k) in_c[k].push_back(ci[k]), out_c[k].push_back(co[k]);
  }
  std::vector<Eigen::Vector2d> samples;
  if (in_c[0].size() < 5) return samples;
  Eigen::Vector3d cin, cout;
  for (int k = 0; k < 3; ++k) {
    std::nth_element(in_c[k].begin(), in_c[k].begin() + in_c[k].size() / 2, in_c[k].end());
    std::nth_element(out_c[k].begin(), out_c[k].begin() + out_c[k].size() / 2, out_c[k].end());
    cin[k] = in_c[k][in_c[k].size() / 2];
    cout[k] = out_c[k][out_c[k].size() / 2];
  }
  const Eigen::Vector3d d = cout - cin;
  if (d.norm() < 0.05) return samples;  // no contrast across this side
  const double step = 0.25;
  for (double s : ts) {
    const Eigen::Vector2d c = a + s * along;
    double prev_tau = -half, prev_f = NAN;
    for (double tau = -half; tau <= half + 1e-9; tau += step) {
      const cv::Vec3f px = bilinear(img, c.x() + tau * out_n.x(), c.y() + tau * out_n.y());
      if (std::isnan(px[0])) break;
      const double f = (Eigen::Vector3d(px[0], px[1], px[2]) - cin).dot(d) / d.squaredNorm();
      if (!std::isnan(prev_f) && prev_f < 0.5 && f >= 0.5) {
        const double t = prev_tau + (0.5 - prev_f) / (f - prev_f) * (tau - prev_tau);
        samples.push_back(c + t * out_n);
        break;
      }
      prev_tau = tau;
      prev_f = f;
    }
  }
  return samples;
}

Eigen::Vector2d intersect(const Line2d& l1, const Line2d& l2) {
  // l1.point + s l1.dir = l2.point + t l2.dir
  Eigen::Matrix2d A;
  A << l1.dir, -l2.dir;
  const Eigen::Vector2d st = A.colPivHouseholderQr().solve(l2.point - l1.point);
  return l1.point + st[0] * l1.dir;
}

struct QuadCorners {
  std::array<Eigen::Vector2d, 4> undistorted_px;  // tl, tr, br, bl
  double line_rms_px = 0.0;
  int samples = 0;
};

/// Sub-pixel lines of the quadrilateral's four sides, their intersections, ordered tl, tr, br, bl.
std::optional<QuadCorners> refineQuad(const cv::Mat3f& img, const CameraModel& cam, const std::vector<cv::Point2f>& quad,
                                      const ImageTargetOptions& o, std::string* why) {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (const auto& p : quad) centre += Eigen::Vector2d(p.x, p.y);
  centre /= 4.0;
  std::array<Line2d, 4> lines;
  QuadCorners out;
  double ss = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d a(quad[i].x, quad[i].y), b(quad[(i + 1) % 4].x, quad[(i + 1) % 4].y);
    std::vector<Eigen::Vector2d> pts;
    for (const auto& s : edgeSamples(img, a, b, centre, o)) pts.push_back(undistortedPixel(cam, s));
    const auto line = fitLine(pts);
    if (!line) {
      *why = "too few sub-pixel edge samples on a side (low contrast or occluded)";
      return std::nullopt;
    }
    lines[i] = *line;
    out.samples += line->samples;
    ss += line->rms_px * line->rms_px * line->samples;
  }
  out.line_rms_px = std::sqrt(ss / std::max(out.samples, 1));
  // Sides i-1 and i meet at vertex i.
  std::array<Eigen::Vector2d, 4> corner;
  for (int i = 0; i < 4; ++i) {
    corner[i] = intersect(lines[(i + 3) % 4], lines[i]);
    const Eigen::Vector2d vertex = undistortedPixel(cam, Eigen::Vector2d(quad[i].x, quad[i].y));
    if ((corner[i] - vertex).norm() > o.max_corner_shift_px) {
      *why = "a fitted corner moved " + std::to_string((corner[i] - vertex).norm()) + " px from the outline's vertex";
      return std::nullopt;
    }
  }
  // Order by the image's up direction: the two sides nearer horizontal are top and bottom.
  std::array<int, 4> horizontal_sides{}, vertical_sides{};
  int nh = 0, nv = 0;
  for (int i = 0; i < 4; ++i) {
    if (std::abs(lines[i].dir.x()) > std::abs(lines[i].dir.y())) {
      if (nh < 2) horizontal_sides[nh] = i;
      ++nh;
    } else {
      if (nv < 2) vertical_sides[nv] = i;
      ++nv;
    }
  }
  if (nh != 2 || nv != 2) {
    *why = "the outline is rolled by about 45°; its top cannot be told from its side";
    return std::nullopt;
  }
  auto meanOf = [&](int side) { return 0.5 * (corner[side] + corner[(side + 1) % 4]); };
  const int top = meanOf(horizontal_sides[0]).y() < meanOf(horizontal_sides[1]).y() ? horizontal_sides[0] : horizontal_sides[1];
  const int bottom = top == horizontal_sides[0] ? horizontal_sides[1] : horizontal_sides[0];
  const int left = meanOf(vertical_sides[0]).x() < meanOf(vertical_sides[1]).x() ? vertical_sides[0] : vertical_sides[1];
  const int right = left == vertical_sides[0] ? vertical_sides[1] : vertical_sides[0];
  out.undistorted_px = {intersect(lines[top], lines[left]), intersect(lines[top], lines[right]),
                        intersect(lines[bottom], lines[right]), intersect(lines[bottom], lines[left])};
  return out;
}

}  // namespace

bool ImageTargetOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(colour_tolerance > 0.0)) return fail("colour_tolerance must be > 0");
  if (!(lightness_weight >= 0.0)) return fail("lightness_weight must be >= 0");
  if (min_foreground_area_px < 16) return fail("min_foreground_area_px must be >= 16");
  if (!(min_surround_fraction > 0.0 && min_surround_fraction <= 1.0)) return fail("min_surround_fraction must be in (0, 1]");
  if (!(polygon_epsilon_fraction > 0.0 && polygon_epsilon_fraction < 0.2)) return fail("polygon_epsilon_fraction must be in (0, 0.2)");
  if (!(profile_spacing_px > 0.0) || !(profile_half_length_px >= 1.0))
    return fail("profile_spacing_px must be > 0 and profile_half_length_px >= 1");
  if (!(corner_exclusion_fraction >= 0.0 && corner_exclusion_fraction < 0.4)) return fail("corner_exclusion_fraction must be in [0, 0.4)");
  if (!(max_corner_shift_px > 0.0)) return fail("max_corner_shift_px must be > 0");
  if (!(corner_sigma_px > 0.0)) return fail("corner_sigma_px must be > 0");
  if (!(max_incidence_deg > 0.0 && max_incidence_deg < 90.0)) return fail("max_incidence_deg must be in (0, 90)");
  return refine.geometry.isValid(why);
}

Eigen::Vector2d undistortPixel(const CameraModel& cam, const Eigen::Vector2d& uv) {
  Eigen::Vector2d n = normalisedOfUndistorted(cam, uv);
  if (cam.distortion.isZero()) return n;
  // Fixed point: move the estimate by the pixel error of its distorted projection.
  for (int it = 0; it < 30; ++it) {
    Eigen::Vector2d proj;
    if (!cam.project(Eigen::Vector3d(n.x(), n.y(), 1.0), &proj, 0.0)) break;
    const Eigen::Vector2d err = uv - proj;
    n += Eigen::Vector2d(err.x() / cam.K(0, 0), err.y() / cam.K(1, 1));
    if (err.norm() < 1e-6) break;
  }
  return n;
}

bool rectanglePoseFromHomography(const std::array<Eigen::Vector2d, 4>& x, const Eigen::Vector2d& size,
                                 Eigen::Isometry3d* T) {
  const Eigen::Vector2d h = 0.5 * size;
  const std::array<Eigen::Vector2d, 4> X = {Eigen::Vector2d(-h.x(), h.y()), Eigen::Vector2d(h.x(), h.y()),
                                            Eigen::Vector2d(h.x(), -h.y()), Eigen::Vector2d(-h.x(), -h.y())};
  // Direct linear transform x ~ H X; four correspondences determine H exactly.
  Eigen::Matrix<double, 8, 9> A;
  for (int i = 0; i < 4; ++i) {
    const double Xx = X[i].x(), Xy = X[i].y(), u = x[i].x(), v = x[i].y();
    A.row(2 * i) << -Xx, -Xy, -1, 0, 0, 0, u * Xx, u * Xy, u;
    A.row(2 * i + 1) << 0, 0, 0, -Xx, -Xy, -1, v * Xx, v * Xy, v;
  }
  Eigen::JacobiSVD<Eigen::Matrix<double, 8, 9>> svd(A, Eigen::ComputeFullV);
  const Eigen::Matrix<double, 9, 1> hv = svd.matrixV().col(8);
  Eigen::Matrix3d H;
  H << hv[0], hv[1], hv[2], hv[3], hv[4], hv[5], hv[6], hv[7], hv[8];
  // H = λ [r1 r2 t]; the scale follows from |r1| = |r2| = 1 (the known metric size).
  const double lambda = 2.0 / (H.col(0).norm() + H.col(1).norm());
  if (!std::isfinite(lambda)) return false;
  Eigen::Vector3d r1 = lambda * H.col(0), r2 = lambda * H.col(1), t = lambda * H.col(2);
  if (t.z() < 0) r1 = -r1, r2 = -r2, t = -t;
  Eigen::Matrix3d R;
  R << r1, r2, r1.cross(r2);
  Eigen::JacobiSVD<Eigen::Matrix3d> polar(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  R = polar.matrixU() * polar.matrixV().transpose();
  if (R.determinant() < 0 || !R.allFinite() || !(t.z() > 0)) return false;
  T->setIdentity();
  T->linear() = R;
  T->translation() = t;
  return true;
}

ImageTargetResult detectImageTarget(const cv::Mat& image_bgr, const CameraModel& camera, const TargetSpec& spec,
                                    const ImageTargetOptions& o) {
  assert(spec.isValid());
  assert(o.isValid());
  ImageTargetResult result;
  auto fail = [&](const std::string& why) {
    result.ok = false;
    result.failure = "image: " + why;
    return result;
  };
  if (image_bgr.empty() || image_bgr.type() != CV_8UC3) return fail("no 8-bit colour image");
  if (!camera.isValid()) return fail("invalid camera model");

  std::string why;
  const cv::Mat1b cls = classifyColours(image_bgr, spec, o);
  const auto fg = findForeground(cls, o, &why);
  if (!fg) return fail(why);
  const auto bg = findBackground(cls, *fg, o, &why);
  if (!bg) return fail(why);

  cv::Mat3f img;
  image_bgr.convertTo(img, CV_32FC3, 1.0 / 255.0);
  std::array<std::array<Eigen::Vector2d, 4>, 2> normalised;
  double ss = 0.0;
  for (int rect = 0; rect < 2; ++rect) {
    const auto quad = refineQuad(img, camera, rect == 0 ? bg->quad : fg->quad, o, &why);
    if (!quad) return fail(std::string(rect == 0 ? "background" : "foreground") + " outline: " + why);
    result.edge_samples += quad->samples;
    ss += quad->line_rms_px * quad->line_rms_px * quad->samples;
    for (int k = 0; k < 4; ++k) {
      normalised[rect][k] = normalisedOfUndistorted(camera, quad->undistorted_px[k]);
      Eigen::Vector2d px;
      camera.project(Eigen::Vector3d(normalised[rect][k].x(), normalised[rect][k].y(), 1.0), &px, 0.0);
      result.corners_px[cornerIndex(rect, k)] = px;
    }
  }
  result.line_rms_px = std::sqrt(ss / std::max(result.edge_samples, 1));

  // 3D corners of each rectangle from its own homography (Sec. 5.1: up to scale, fixed by the size).
  for (int rect = 0; rect < 2; ++rect) {
    Eigen::Isometry3d T_camera_rect;
    if (!rectanglePoseFromHomography(normalised[rect], rectangleSize(spec, rect), &T_camera_rect))
      return fail("degenerate homography (target seen edge-on?)");
    const double incidence = std::acos(std::clamp(T_camera_rect.linear().col(2).dot(-T_camera_rect.translation().normalized()),
                                                  -1.0, 1.0)) * 180.0 / M_PI;
    if (incidence > o.max_incidence_deg)
      return fail("the target is seen edge-on (" + std::to_string(incidence) + "° from facing the camera, at most " +
                  std::to_string(o.max_incidence_deg) + "°)");
    const Eigen::Vector2d h = 0.5 * rectangleSize(spec, rect);
    const Eigen::Vector3d local[4] = {{-h.x(), h.y(), 0}, {h.x(), h.y(), 0}, {h.x(), -h.y(), 0}, {-h.x(), -h.y(), 0}};
    for (int k = 0; k < 4; ++k) result.initial_corners[cornerIndex(rect, k)] = T_camera_rect * local[k];
  }

  // Joint refinement: corners reproject onto the detected corners, geometry as the target's.
  const double fx = camera.K(0, 0), fy = camera.K(1, 1);
  auto measurements = [&](const TargetCorners& c, std::vector<double>& r) {
    for (int i = 0; i < kNumCorners; ++i) {
      const double z = std::max(c[i].z(), 1e-3);
      const Eigen::Vector2d& m = normalised[i / 4][i % 4];
      r.push_back((c[i].x() / z - m.x()) * fx / o.corner_sigma_px);
      r.push_back((c[i].y() / z - m.y()) * fy / o.corner_sigma_px);
    }
  };
  result.refine = refineCorners(result.initial_corners, spec, measurements, o.refine);
  result.corners = result.refine.corners;
  double sr = 0.0;
  for (int i = 0; i < kNumCorners; ++i) {
    const Eigen::Vector3d& c = result.corners[i];
    if (!(c.z() > 0)) return fail("refined corners fell behind the camera");
    const Eigen::Vector2d& m = normalised[i / 4][i % 4];
    sr += std::pow((c.x() / c.z() - m.x()) * fx, 2) + std::pow((c.y() / c.z() - m.y()) * fy, 2);
  }
  result.reprojection_rms_px = std::sqrt(sr / kNumCorners);
  result.ok = true;
  return result;
}

}  // namespace semmap::calib
