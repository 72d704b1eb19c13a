// The fingertip corner extractor (corners.h): one corner from its two edges,
// their intersection, its covariance and gates; the corner models of the
// gripper; extract_corners. The stages it uses: corners_internal.h.
#include "selfview/detect/corners.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <opencv2/imgproc.hpp>

#include "corners_internal.h"
#include "selfview/differential.h"
#include "selfview/pcc.h"

namespace selfview::detect {

std::vector<CornerModel> corner_models(const Scenario& s, const Eigen::Isometry3d& cam_from_gripper) {
  const Fingers& f = s.fingers;
  const double a = 0.5 * f.opening_m, b = a + f.thickness_m, h = 0.5 * f.depth_m;
  const Eigen::Vector3d cam = cam_from_gripper.inverse().translation();
  std::vector<CornerModel> out;
  for (const GripperPoint& g : s.gripper_points) {
    const Eigen::Vector3d& p = g.in_gripper;
    const double ax = std::abs(p.x());
    const bool on_inner = std::abs(ax - a) < 1e-9, on_outer = std::abs(ax - b) < 1e-9;
    if ((!on_inner && !on_outer) || std::abs(std::abs(p.y()) - h) > 1e-9 || std::abs(p.z()) > 1e-9)
      throw std::invalid_argument("corner model: gripper point '" + g.name + "' is not a fingertip corner");
    // The corner's x face: outward normal away from the finger's other x face.
    const double sx = p.x() > 0 ? 1.0 : -1.0;
    const Eigen::Vector3d nx(on_inner ? -sx : sx, 0, 0), ny(0, p.y() > 0 ? 1 : -1, 0), nz(0, 0, 1);
    auto faces_camera = [&](const Eigen::Vector3d& n) { return n.dot(cam - p) > 0.0; };
    // The three box edges at the corner, pointing into the box, with their two faces.
    struct Edge {
      Eigen::Vector3d dir;
      double len;
      bool seen;
      bool in_contact_plane;
    };
    const Edge edges[3] = {
        {-nx, f.thickness_m, faces_camera(ny) || faces_camera(nz), true},
        {-ny, f.depth_m, faces_camera(nx) || faces_camera(nz), true},
        {-nz, f.length_m, faces_camera(nx) || faces_camera(ny), false},
    };
    std::vector<const Edge*> seen;
    for (const Edge& e : edges)
      if (e.seen) seen.push_back(&e);
    CornerModel m;
    if (seen.size() == 3) {  // prefer the two on the contact plane
      m.has_side = true;
      m.side_dir = seen[2]->dir;
      m.side_len_m = seen[2]->len;
      seen.erase(seen.begin() + 2);
    }
    m.name = g.name;
    m.in_gripper = p;
    m.edge_radius_m = f.edge_radius_m;
    m.face_normal[0] = nx, m.face_normal[1] = ny, m.face_normal[2] = nz;
    for (size_t k = 0; k < 2; ++k) {
      if (k < seen.size()) {
        m.edge_dir[k] = seen[k]->dir;
        m.edge_len_m[k] = seen[k]->len;
      } else {
        m.edge_len_m[k] = 0.0;  // hidden: the corner cannot be extracted in this view
      }
    }
    out.push_back(m);
  }
  return out;
}

std::optional<Eigen::Vector2d> edge_line_corner_px(const CameraModel& cam, const CornerModel& m,
                                                   const Eigen::Isometry3d& cam_from_gripper) {
  const double r = m.edge_radius_m;
  if (!(r > 0.0)) return project(cam, cam_from_gripper * m.in_gripper);
  if (!(m.edge_len_m[0] > 0.0 && m.edge_len_m[1] > 0.0)) return std::nullopt;
  const Eigen::Vector3d& p = m.in_gripper;
  const Eigen::Vector3d centre = cam_from_gripper.inverse().translation();  // the camera's, gripper frame
  Eigen::Vector3d line_plane[2];  // normals of the planes through the camera centre, camera frame
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d& e = m.edge_dir[k];
    Eigen::Vector3d n[2];
    int faces = 0;
    for (const Eigen::Vector3d& f : m.face_normal)
      if (std::abs(f.dot(e)) < 1e-9 && faces < 2) n[faces++] = f;
    if (faces != 2) return std::nullopt;
    const Eigen::Vector3d axis = p - r * (n[0] + n[1]);  // a point on the cylinder's axis
    const Eigen::Vector3d c = centre - axis;
    double a = n[0].dot(c), b = n[1].dot(c);
    const bool sees0 = a > r, sees1 = b > r;  // the face's plane has the camera in front of it
    Eigen::Vector3d normal;  // the surface normal along the generator that is the image line
    if (sees0 && sees1) {
      normal = (n[0] + n[1]).normalized();
    } else if (sees0 != sees1) {
      if (sees1) std::swap(n[0], n[1]), std::swap(a, b);
      // normal = cos(t) n0 + sin(t) n1 with normal . c = r: the plane through the camera centre and the
      // generator is tangent there. At t = 0, normal . c = a > r; at pi/2, b <= r.
      const double t = std::atan2(b, a) + std::acos(r / std::hypot(a, b));
      normal = std::cos(t) * n[0] + std::sin(t) * n[1];
    } else {
      return std::nullopt;
    }
    line_plane[k] = cam_from_gripper.linear() * e.cross(axis + r * normal - centre);
  }
  // A plane N through the camera centre is the image line N . (x, y, 1) = 0 in ideal normalised
  // coordinates; two meet at N0 x N1.
  const Eigen::Vector3d h = line_plane[0].cross(line_plane[1]);
  if (!(std::abs(h.z()) > 1e-12 * h.norm())) return std::nullopt;
  const auto xd = distort_normalised(cam.kdu, h.head<2>() / h.z());
  if (!xd) return std::nullopt;
  return normalised_to_pixel(cam, *xd);
}

namespace corner_detail {

bool over_plate_discs(const CameraModel& cam, const ContactPlate& plate, const Eigen::Vector2d& centre,
                      const Eigen::Vector2d& d, double s0, double s1, double margin_px) {
  if (!(plate.cols > 0 && plate.rows > 0 && plate.pitch_m > 0.0 && plate.disc_radius_m > 0.0) || !(s1 >= s0))
    return false;
  const Eigen::Isometry3d plate_from_cam = plate.cam_from_plate.inverse();
  const Eigen::Vector3d origin = plate_from_cam.translation();
  // Near a disc: some point within margin_px of px (its centre and eight round it) back-projects
  // into one of the lattice's discs.
  auto near_disc = [&](const Eigen::Vector2d& px) {
    for (int a = -1; a < 8; ++a) {
      const Eigen::Vector2d q = a < 0 ? px : px + margin_px * Eigen::Vector2d(std::cos(a * M_PI / 4), std::sin(a * M_PI / 4));
      const Eigen::Vector3d ray = plate_from_cam.linear() * back_project_ray(cam, q);
      if (!(std::abs(ray.z()) > 1e-12)) continue;
      const double t = -origin.z() / ray.z();
      if (!(t > 0.0)) continue;
      const Eigen::Vector3d x = origin + t * ray;
      const double i = std::clamp(std::round(x.x() / plate.pitch_m), 0.0, double(plate.cols - 1));
      const double j = std::clamp(std::round(x.y() / plate.pitch_m), 0.0, double(plate.rows - 1));
      if (std::hypot(x.x() - i * plate.pitch_m, x.y() - j * plate.pitch_m) <= plate.disc_radius_m) return true;
    }
    return false;
  };
  for (double s = s0; s <= s1 + 1e-9; s += 1.0)
    if (!near_disc(centre + s * d)) return false;
  return near_disc(centre + s1 * d);
}

bool dark_on_both_sides(const cv::Mat& img, const CameraModel& cam, const Line& line, const Eigen::Vector2d& centre,
                        const Eigen::Vector2d& d, double s0, double s1, double off_px) {
  const Eigen::Vector2d n(-line.dir.y(), line.dir.x());
  // The grey levels off_px either side of the line (distorted pixels) where it passes scan position s.
  auto sides = [&](double s, float* a, float* b) {
    const Eigen::Vector2d q = to_ideal(cam, centre + s * d);
    const Eigen::Vector2d on = line.point + line.dir.dot(q - line.point) * line.dir;
    const auto pa = from_ideal(cam, on + off_px * n), pb = from_ideal(cam, on - off_px * n);
    if (!pa || !pb) return false;
    const auto va = sample(img, pa->x(), pa->y()), vb = sample(img, pb->x(), pb->y());
    if (!va || !vb) return false;
    *a = *va, *b = *vb;
    return true;
  };
  // The step where the edge shows: its two sides over the 10 px beyond its nearest inlier.
  double sum_a = 0.0, sum_b = 0.0;
  int k = 0;
  for (double s = line.nearest_s; s <= line.nearest_s + 10.0; s += 1.0) {
    float a, b;
    if (sides(s, &a, &b)) sum_a += a, sum_b += b, ++k;
  }
  if (k == 0) return false;
  const double mid = 0.5 * (sum_a + sum_b) / k;
  std::vector<float> brighter;
  for (double s = s0; s <= s1 + 1e-9; s += 1.0) {
    float a, b;
    if (!sides(s, &a, &b)) return false;
    brighter.push_back(std::max(a, b));
  }
  if (brighter.empty()) return false;
  std::nth_element(brighter.begin(), brighter.begin() + brighter.size() / 2, brighter.end());
  return brighter[brighter.size() / 2] < mid;
}

Attempt attempt(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                const Eigen::Vector2d dir[2], const double len_px[2], const std::optional<Eigen::Vector2d>& side,
                double radius, const CornerOptions& o, const ContactPlate* plate) {
  Attempt at;
  at.q.search_radius_px = radius;
  const double cosang = std::clamp(dir[0].dot(dir[1]), -1.0, 1.0);
  const double tanang = std::tan(std::acos(std::abs(cosang)));
  const double half = radius + 3.0;  // first pass: scan half-width
  Line lines[2], scan_lines[2];  // the lines intersected; the scan lines' lines, which the checks use
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector2d d = dir[k], n(-d.y(), d.x());
    const Eigen::Vector2d other = dir[1 - k];
    // The other edge crosses this edge's scan lines on its side when the angle is acute.
    const double other_side = other.dot(n) >= 0 ? 1.0 : -1.0;
    const bool acute = other.dot(d) > 0.0;
    const double far = std::min(o.far_px, len_px[k] - 2.0);
    // At an acute corner the other edge runs close beside this one: scan only
    // where it is at least 3.5 px away, outside the blur and centroid window.
    double near = acute ? std::max(o.near_px, 3.5 / std::max(tanang, 1e-3)) : o.near_px;
    // Likewise the third box edge, where it leaves the corner at a small
    // angle to this one: its step must stay outside the profile's flanks.
    if (side && side->dot(d) > 0.0) {
      const double t = std::tan(std::acos(std::min(1.0, side->dot(d))));
      const double clear = (kFlankInnerPx + kFlankSpanPx + 0.5) / std::max(t, 1e-3);
      if (clear < 0.5 * (std::min(o.far_px, len_px[k] - 2.0))) near = std::max(near, clear);
    }
    // The intersection amplifies an edge's error by 1/sin(angle): scan
    // proportionally more lines where the edges meet at a small angle.
    const double step = o.step_px * std::max(0.35, std::sqrt(1.0 - cosang * cosang));
    auto wide = [&](double s, double* lo, double* hi) {
      const double limit = acute ? s * tanang - 2.5 : std::numeric_limits<double>::infinity();
      *lo = other_side < 0 ? std::max(-half, -limit) : -half;
      *hi = other_side > 0 ? std::min(half, limit) : half;
    };
    int scanned = 0;
    double fine_width = 0.0;
    // Every other scan line is enough for the RANSAC hypothesis.
    const ScanPattern coarse_pattern{near, std::min(far, near + kCoarseSpanPx), 2.0 * step};
    const std::vector<Peak> coarse = scan_edge(img, cam, centre, d, coarse_pattern, o, 1.0, wide, &scanned);
    std::vector<EdgePoint> pts = straight_edge(coarse, d, 0.6, 10.0 * M_PI / 180.0);
    const EdgeBlur blur = edge_blur(img, cam, centre, d, coarse_pattern, o, wide, coarse);
    const double flank_inner = blur.flank_inner;
    // near_px clears the other edge's step at the nominal blur; a blurrier edge needs the scan lines
    // that many times farther out.
    near = std::max(near, o.near_px * blur.blur_scale);
    const ScanPattern fine{near, far, step, o.middle_step_factor};
    at.q.span_px[k][0] = near, at.q.span_px[k][1] = far;
    at.q.band_half_px[k] = o.step_fit ? kStepFitHalfPx * blur.blur_scale : kCentroidHalfPx;
    // Second pass: the strongest peak within +-1.5 px of the RANSAC line on
    // each scan line, for the robust least-squares fit below.
    if (const auto first = fit_line(pts, 2, false)) {
      const Eigen::Vector2d nn(-first->dir.y(), first->dir.x());
      const double sgn = nn.dot(n) >= 0 ? 1.0 : -1.0, cosn = std::max(0.2, std::abs(nn.dot(n)));
      const Eigen::Vector2d m = to_ideal(cam, centre);
      auto narrow = [&](double s, double* lo, double* hi) {
        // Offset across the edge, at distance s along it, of the first line.
        const double off = sgn * nn.dot(first->point - (m + s * d)) / cosn;
        double wlo, whi;
        wide(s, &wlo, &whi);
        *lo = std::max(wlo, off - 1.5);
        *hi = std::min(whi, off + 1.5);
      };
      scanned = 0;
      const std::vector<Peak> close =
          o.step_fit ? scan_runs(img, cam, centre, d, fine, o, narrow, &scanned, flank_inner, blur.blur_scale)
               : scan_edge(img, cam, centre, d, fine, o, 0.5, narrow, &scanned, flank_inner);
      pts = strongest_per_line(close);
      if (o.pixel_line_fit) fine_width = median_width(close);  // its blur width
    }
    at.q.scanned[k] = scanned;
    const auto line = fit_line(pts, o.min_edge_points);
    if (!line) {
      at.reason = "edge " + std::to_string(k) + ": too few edge points";
      return at;
    }
    int in_image = 0;  // scan lines fully inside the image
    for (double s = near; s <= far; s = fine.next(s)) {
      const Eigen::Vector2d b = centre + s * d;
      in_image += cam.in_image(b + (half + 3.0) * n) && cam.in_image(b - (half + 3.0) * n);
    }
    lines[k] = scan_lines[k] = *line;
    at.q.residual_px[k] = line->residual;
    at.q.point_sigma_px[k] = line->point_sigma;
    at.q.inliers[k] = line->inliers;
    const double allowed = std::max(o.max_residual_px, o.max_residual_sigmas * line->point_sigma);
    if (line->residual > allowed) {
      at.reason = "edge " + std::to_string(k) + ": not straight (residual " + std::to_string(line->residual) +
                  " px, allowed " + std::to_string(allowed) + " px)";
      return at;
    }
    // The edge's inliers must reach to within support_px of the corner. On the plate of a PCC image
    // the stretch between may instead lie over a disc, where a finger as dark as the disc shows no
    // step: the line is then extrapolated over it (its covariance grows accordingly). The disc's
    // rim stays out of reach of the scan lines' flank tests (kFlankInnerPx + kFlankSpanPx) and
    // the blur, so that much beside a disc counts as over it.
    const double gap_end = line->nearest_s - (o.support_px - o.near_px);
    if (gap_end > near &&
        !(plate &&
          over_plate_discs(cam, *plate, centre, d, near, gap_end,
                           (kFlankInnerPx + kFlankSpanPx) * blur.blur_scale + 1.0) &&
          dark_on_both_sides(img, cam, *line, centre, d, near, gap_end, 4.0 * blur.blur_scale))) {
      at.reason = "edge " + std::to_string(k) + ": does not reach the corner";
      return at;
    }
    if (line->inliers < o.min_coverage * in_image) {
      at.reason = "edge " + std::to_string(k) + ": broken (" + std::to_string(line->inliers) + " of " +
                  std::to_string(in_image) + " scan lines)";
      return at;
    }
    if (std::abs(line->dir.dot(d)) < std::cos(o.max_turn_deg * M_PI / 180.0)) {
      at.reason = "edge " + std::to_string(k) + ": not in the predicted direction";
      return at;
    }
    if (o.step_fit && o.pixel_line_fit) {
      // The line again, from every pixel run it crosses between the scan lines that kept their
      // points (fit_edge_pixels); where that fit fails, the scan lines' line stands.
      EdgeBand band;
      band.centre = centre, band.d = d, band.near = near, band.far = far;
      band.half = o.pixel_fit_half_px * blur.blur_scale, band.clear = flank_inner;
      band.avoid.push_back(dir[1 - k]);
      if (side) band.avoid.push_back(*side);
      const Eigen::Vector2d ln(-line->dir.y(), line->dir.x());
      const double tol = std::max(kMinInlierPx, 3.0 * line->residual);
      for (const EdgePoint& e : pts)
        if (std::abs(ln.dot(e.q - line->point)) <= tol) band.support.push_back(e.s);
      std::sort(band.support.begin(), band.support.end());
      band.reach = 0.5 * fine.step * fine.middle + 1.0;
      const double w0 = fine_width > 0.0 ? fine_width : 0.8 * blur.blur_scale;
      if (const auto f = fit_edge_pixels(img, cam, *line, band, w0, o.gamma)) {
        // Kept only where it agrees with the scan lines' line at both ends of the edge, within three
        // of that line's standard deviations there: a fit drawn off by something in the band the
        // scan lines' flank tests refused (a shadow's edge, a disc touching the finger) is not taken.
        const Eigen::Vector2d fn(-f->dir.y(), f->dir.x());
        bool agrees = true;
        for (const double s_end : {near, far}) {
          const Eigen::Vector2d q = to_ideal(cam, centre + s_end * d);
          const Eigen::Vector2d on_scan = line->point + line->dir.dot(q - line->point) * line->dir;
          agrees = agrees && std::abs(fn.dot(on_scan - f->point)) <= 3.0 * std::sqrt(offset_variance(*line, on_scan));
        }
        if (agrees) lines[k].point = f->point, lines[k].dir = f->dir, at.q.band_half_px[k] = band.half;
      }
    }
  }
  for (int k = 0; k < 2; ++k) {
    at.q.edge_point[k] = lines[k].point;
    at.q.edge_dir[k] = lines[k].dir;
  }
  at.q.angle_deg = std::acos(std::min(1.0, std::abs(scan_lines[0].dir.dot(scan_lines[1].dir)))) * 180.0 / M_PI;
  at.q.gradient = 0.5 * (lines[0].gradient + lines[1].gradient);
  if (at.q.angle_deg < o.min_angle_deg) {
    at.reason = "edges too close to parallel";
    return at;
  }
  // Intersection in ideal coordinates: p0 + a d0 = p1 + b d1.
  Eigen::Matrix2d A;
  A << lines[0].dir, -lines[1].dir;
  const Eigen::Vector2d ab = A.partialPivLu().solve(lines[1].point - lines[0].point);
  const Eigen::Vector2d corner_ideal = lines[0].point + ab(0) * lines[0].dir;
  const auto px = from_ideal(cam, corner_ideal);
  if (!px || !cam.in_image(*px)) {
    at.reason = "intersection outside the image";
    return at;
  }
  // Covariance of the intersection: the edges' offset errors e_k along their
  // normals n_k move it by N^-1 e, N = [n_0^T; n_1^T]. (Ideal and distorted
  // pixels differ by well under 1% in scale here; the ideal figure is kept.)
  {
    Eigen::Matrix2d N;
    N << -scan_lines[0].dir.y(), scan_lines[0].dir.x(), -scan_lines[1].dir.y(), scan_lines[1].dir.x();
    const Eigen::Matrix2d Ni = N.inverse();
    const Eigen::Vector2d v(offset_variance(scan_lines[0], corner_ideal), offset_variance(scan_lines[1], corner_ideal));
    at.q.covariance_px2 = Ni * v.asDiagonal() * Ni.transpose();
    at.q.std_px = std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(at.q.covariance_px2).eigenvalues()(1));
    if (!(at.q.std_px <= o.max_std_px)) {
      at.reason = "too uncertain (std " + std::to_string(at.q.std_px) + " px)";
      return at;
    }
  }
  at.q.offset_px = (*px - centre).norm();
  if (at.q.offset_px > radius + 2.0) {
    at.reason = "intersection outside the search region";
    return at;
  }
  at.ok = true;
  at.px = *px;
  return at;
}

void check_inputs(const cv::Mat& gray, const CornerOptions& o) {
  if (gray.empty()) throw std::invalid_argument("corners: empty image");
  if (gray.type() != CV_8UC1) throw std::invalid_argument("corners: expected an 8-bit grey image");
  if (!(o.gamma > 0.0 && std::isfinite(o.gamma)))
    throw std::invalid_argument("corners: gamma must be positive, got " + std::to_string(o.gamma));
  if (!(o.pixel_fit_half_px >= 1.0 && std::isfinite(o.pixel_fit_half_px)))
    throw std::invalid_argument("corners: pixel_fit_half_px must be at least 1 px, got " +
                                std::to_string(o.pixel_fit_half_px));
}

bool predict(const CameraModel& cam, const CornerModel& m, const Eigen::Isometry3d& T, Eigen::Vector2d* c,
             Eigen::Vector2d* rounding, Eigen::Vector2d dir[2], double len_px[2],
             std::optional<Eigen::Vector2d>* side, double* side_len_px) {
  const auto p = project(cam, T * m.in_gripper);
  if (!p) return false;
  *c = *p;
  rounding->setZero();
  if (m.edge_radius_m > 0.0) {
    const auto q = edge_line_corner_px(cam, m, T);
    if (!q) return false;
    *rounding = *q - *p;
    *c = *q;
  }
  side->reset();
  if (m.has_side) {
    const auto q = project(cam, T * (m.in_gripper + 0.003 * m.side_dir));
    if (q && (*q - *p).norm() > 1e-6) *side = (*q - *p).normalized();
    if (side_len_px) {
      // Image length of the whole edge (its far end may be behind the camera: then long).
      const auto e = project(cam, T * (m.in_gripper + m.side_len_m * m.side_dir));
      *side_len_px = e ? (*e - *p).norm() : std::numeric_limits<double>::infinity();
    }
  }
  for (int k = 0; k < 2; ++k) {
    if (!(m.edge_len_m[k] > 0.0)) return false;
    const double step = std::min(m.edge_len_m[k], 0.005);
    const auto q = project(cam, T * (m.in_gripper + step * m.edge_dir[k]));
    if (!q) return false;
    const Eigen::Vector2d d = *q - *p;
    if (d.norm() < 1e-6) return false;
    dir[k] = d.normalized();
    len_px[k] = d.norm() * m.edge_len_m[k] / step;
  }
  return true;
}

}  // namespace corner_detail

namespace {

using namespace corner_detail;

std::vector<Eigen::Vector2d> candidates(const cv::Mat& img, const Eigen::Vector2d& around, double radius,
                                        int max_count) {
  const int x0 = std::max(0, int(around.x() - radius)), y0 = std::max(0, int(around.y() - radius));
  const int x1 = std::min(img.cols, int(around.x() + radius) + 1), y1 = std::min(img.rows, int(around.y() + radius) + 1);
  std::vector<Eigen::Vector2d> out;
  if (x1 - x0 < 8 || y1 - y0 < 8) return out;
  std::vector<cv::Point2f> pts;
  cv::goodFeaturesToTrack(img(cv::Rect(x0, y0, x1 - x0, y1 - y0)), pts, max_count, 0.02, 4.0, cv::noArray(), 5);
  for (const auto& p : pts) out.emplace_back(p.x + x0, p.y + y0);
  std::sort(out.begin(), out.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a - around).squaredNorm() < (b - around).squaredNorm();
  });
  return out;
}

CornerObservation observe(const cv::Mat& img, const CameraModel& cam, const CornerModel& m,
                          const Eigen::Isometry3d& T, const CornerOptions& o, const ContactPlate* plate) {
  CornerObservation obs;
  obs.name = m.name;
  obs.side.reason = "the corner is not found";
  Eigen::Vector2d c, rounding, dir[2];
  double len[2], side_len = 0.0;
  std::optional<Eigen::Vector2d> side;
  if (!predict(cam, m, T, &c, &rounding, dir, len, &side, &side_len)) {
    obs.reason = "not observable from the predicted pose (edges hidden or behind the camera)";
    return obs;
  }
  Attempt best = attempt(img, cam, c, dir, len, side, o.search_radius_px, o, plate);
  for (size_t w = 0; !best.ok && w < o.widen_px.size(); ++w) {
    for (const Eigen::Vector2d& cand : candidates(img, c, o.widen_px[w], 16)) {
      const Attempt a = attempt(img, cam, cand, dir, len, side, o.search_radius_px, o, plate);
      if (a.ok && (!best.ok || a.q.residual_px[0] + a.q.residual_px[1] < best.q.residual_px[0] + best.q.residual_px[1]))
        best = a;
    }
    if (best.ok) best.q.search_radius_px = o.widen_px[w];
  }
  obs.quality = best.q;
  if (!best.ok) {
    obs.reason = best.reason;
    return obs;
  }
  obs.visible = true;
  obs.px = best.px - rounding;  // the sharp corner, where the rounded edges' lines meet is best.px
  obs.quality.offset_px = (best.px - c).norm();
  // The box edge that leaves the contact plane: the third edge (has_side),
  // measured from near the corner; or one of the corner's own two edges
  // (outer and back corners), measured beyond the part the corner used
  // (far_px), so that the line and the corner rest on different pixels.
  int own = -1;
  for (int k = 0; k < 2; ++k)
    if (std::abs(m.edge_dir[k].z()) > 0.5) own = k;
  if (!o.side_edges) {
    obs.side.reason = "side edges off";
  } else if (m.has_side && side) {
    obs.side = measure_side(img, cam, best.px, *side, side_len, dir, 0.0, o);
    obs.side.dir_in_gripper = m.side_dir;
  } else if (own >= 0) {
    obs.side = measure_side(img, cam, best.px, dir[own], len[own], dir, o.far_px + o.step_px, o);
    obs.side.dir_in_gripper = m.edge_dir[own];
  } else {
    obs.side.reason = "no side edge in view";
  }
  return obs;
}

/// Rejects, one at a time, the corner a single pose explains worst while it
/// is off by more than max_px, as long as at least 5 remain to judge by.
void gate_by_pose(const CameraModel& cam, const std::vector<CornerModel>& models, const Eigen::Isometry3d& predicted,
                  double max_px, std::vector<CornerObservation>* obs) {
  for (;;) {
    std::vector<Eigen::Vector3d> ref;
    std::vector<Eigen::Vector2d> px;
    std::vector<size_t> idx;
    for (size_t i = 0; i < obs->size(); ++i) {
      if (!(*obs)[i].visible) continue;
      ref.push_back(predicted * models[i].in_gripper);
      px.push_back((*obs)[i].px);
      idx.push_back(i);
    }
    if (ref.size() < 5) return;
    const MotionEstimate e = refine_motion(cam, ref, px);
    if (!e.ok()) return;
    size_t worst = 0;
    double worst_err = -1.0;
    for (size_t k = 0; k < ref.size(); ++k) {
      const auto p = project(cam, e.cam_new_from_cam * ref[k]);
      const double err = p ? (*p - px[k]).norm() : std::numeric_limits<double>::infinity();
      if (err > worst_err) worst_err = err, worst = k;
    }
    if (worst_err <= max_px) return;
    CornerObservation& bad = (*obs)[idx[worst]];
    bad.visible = false;
    bad.reason = "inconsistent with the other corners (" + std::to_string(worst_err) + " px from their pose)";
  }
}

}  // namespace

CornerOptions offline_corner_options(CornerOptions o) {
  o.pixel_line_fit = true;
  return o;
}

std::vector<CornerObservation> extract_corners(const cv::Mat& gray, const CameraModel& cam,
                                               const std::vector<CornerModel>& models,
                                               const Eigen::Isometry3d& cam_from_gripper,
                                               const CornerOptions& options, const ContactPlate* plate) {
  check_inputs(gray, options);
  const auto extract_at = [&](const Eigen::Isometry3d& predicted) {
    std::vector<CornerObservation> obs;
    obs.reserve(models.size());
    for (const CornerModel& m : models) obs.push_back(observe(gray, cam, m, predicted, options, plate));
    if (options.max_pose_residual_px > 0.0) gate_by_pose(cam, models, predicted, options.max_pose_residual_px, &obs);
    return obs;
  };
  std::vector<CornerObservation> out = extract_at(cam_from_gripper);
  if (!plate) return out;
  // A PCC view: the fingertips lie on the plate, so two corners or more give the pose again (eqs 8-10).
  // A corner the prediction was too far off for is looked for again from it: over a disc it shows no
  // corner feature for the wider search to start from. The second search is kept if it finds more.
  std::vector<Eigen::Vector3d> g;
  std::vector<Eigen::Vector2d> px;
  for (size_t i = 0; i < out.size(); ++i)
    if (out[i].visible) {
      g.push_back(models[i].in_gripper);
      px.push_back(out[i].px);
    }
  if (g.size() < 2 || g.size() == out.size()) return out;
  const PccResult pcc = solve_pcc(cam, plate_facing_away(plate->cam_from_plate), g, px);
  if (!pcc.ok()) return out;
  std::vector<CornerObservation> again = extract_at(pcc.cam_from_gripper);
  const auto found = [](const std::vector<CornerObservation>& c) {
    return std::count_if(c.begin(), c.end(), [](const CornerObservation& o) { return o.visible; });
  };
  return found(again) > found(out) ? again : out;
}

}  // namespace selfview::detect
