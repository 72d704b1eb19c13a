#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "selfview/pcc.h"
#include "selfview/sim/imaging.h"
#include "selfview/sim/self_viewing.h"
#include "paper_scenario.h"
#include "test_files.h"

using namespace selfview;
using namespace selfview::sim;

namespace {

const std::string kPaper = std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/paper.yaml";

const Scenario& paper() { return selfview::test::paper_scenario(); }

/// Angle between the ray of a pixel and a 3D point, as pixels at the focal length.
double ray_error_px(const CameraModel& cam, const Eigen::Vector2d& px, const Eigen::Vector3d& p) {
  const Eigen::Vector3d ray = back_project_ray(cam, px).normalized();
  return cam.fx * ray.cross(p.normalized()).norm();
}

Plane uniform_plane(const Eigen::Isometry3d& cam_from_plane, float albedo) {
  Plane p;
  p.cam_from_plane = cam_from_plane;
  p.material.albedo = albedo;
  return p;
}

Eigen::Isometry3d facing(double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() << 0, 0, z;
  return T;
}

/// A dark box face (albedo 0.2, covering box x < 0 and |y| < 0.2 m) before a bright plane (0.8) that
/// faces the camera at depth z, in ambient light alone: a straight edge of known grey levels.
Scene box_before_plane(const Eigen::Isometry3d& cam_from_box, double z) {
  Scene sc;
  sc.lighting.ambient = 1.0;
  sc.planes.push_back(uniform_plane(facing(z), 0.8f));
  Box box;
  box.cam_from_box = cam_from_box;
  box.lo << -0.2, -0.2, 0.0;
  box.hi << 0.0, 0.2, 0.01;
  for (float& a : box.albedo) a = 0.2f;
  sc.boxes.push_back(box);
  return sc;
}

}  // namespace

TEST(Render, GroundTruthAgreesWithTheCameraModelsRays) {
  const SelfViewSimulator sim(paper());
  std::mt19937_64 rng(1);
  for (int k = 0; k < 3; ++k) {
    const Shot shot = k == 0 ? sim.random_pcc_shot(rng) : k == 1 ? sim.random_plate_shot(rng) : sim.online_shot(5);
    const FrameTruth t = sim.truth(shot);
    for (size_t i = 0; i < t.corners.size(); ++i) {
      const Eigen::Vector3d p = shot.cam_from_gripper * paper().gripper_points[i].in_gripper;
      EXPECT_LT((t.corners[i].px - *project(paper().camera, p)).norm(), 1e-9);
      EXPECT_LT(ray_error_px(paper().camera, t.corners[i].px, p), 1e-9) << t.corners[i].name;
    }
    for (const DiscTruth& d : t.discs) {
      const Eigen::Vector3d c = shot.cam_from_plate *
                                Eigen::Vector3d(d.col * paper().plate.pitch_m, d.row * paper().plate.pitch_m, 0);
      if (c.z() > 0) {
        EXPECT_LT(ray_error_px(paper().camera, d.px, c), 1e-9);
      }
    }
  }
}

TEST(Render, PccShotSatisfiesThePlaneCoincidenceConstraint) {
  const SelfViewSimulator sim(paper());
  std::mt19937_64 rng(2);
  const Shot shot = sim.random_pcc_shot(rng);
  const Eigen::Isometry3d plate_from_gripper = shot.cam_from_plate.inverse() * shot.cam_from_gripper;
  // Eq 5 with m = z: rotation about z only, no translation along z.
  EXPECT_LT((plate_from_gripper.linear().col(2) - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
  EXPECT_LT(std::abs(plate_from_gripper.translation().z()), 1e-12);
  // The plate centre lies inside the fingertips' hull (the inner rectangle here).
  const Eigen::Vector3d centre_in_gripper = plate_from_gripper.inverse() * sim.plate_centre();
  EXPECT_LT(std::abs(centre_in_gripper.x()), 0.5 * paper().fingers.opening_m);
  EXPECT_LT(std::abs(centre_in_gripper.y()), 0.5 * paper().fingers.depth_m);
  // Every corner is seen; the discs under the fingertips are hidden.
  const FrameTruth t = sim.truth(shot);
  for (const auto& c : t.corners) EXPECT_TRUE(c.visible) << c.name;
  int hidden_in_view = 0;
  for (const auto& d : t.discs) hidden_in_view += !d.visible && paper().camera.in_image(d.px, 20.0);
  EXPECT_GT(hidden_in_view, 4);
}

// DiscTruth::whole: the rim and its blurred step in view. A whole disc is visible, and its rim
// stays two blur sigmas and half a pixel inside the image; on plate views (nothing in front of the
// plate) a visible disc that is not whole has its rim within that reach of the border (times the
// disc's aspect: the reach is taken along its shortest radius). Both kinds occur.
TEST(Render, AWholeDiscHasItsRimsBlurInView) {
  const Scenario& s = paper();
  const SelfViewSimulator sim(s);
  const CameraModel& cam = s.camera;
  const double blur = std::sqrt(s.imaging.psf_sigma_px * s.imaging.psf_sigma_px + 1.0 / 12.0);
  const double reach = 2.0 * blur + 0.5;
  std::mt19937_64 rng(31);
  int whole = 0, marginal = 0;
  for (int k = 0; k < 12; ++k) {
    const bool pcc = k % 2 == 1;
    const Shot shot = pcc ? sim.random_pcc_shot(rng) : sim.random_plate_shot(rng);
    const FrameTruth t = sim.truth(shot);
    const Scene scene = sim.scene(shot);
    const Plane& plate = scene.planes[0];
    const double r = plate.material.disc_radius;
    for (const DiscTruth& d : t.discs) {
      if (d.whole) EXPECT_TRUE(d.visible);
      if (!d.visible) continue;
      double border = 1e9, r_min = 1e9, r_max = 0.0;
      for (int a = 0; a < 64; ++a) {
        const double th = 2.0 * M_PI * a / 64.0;
        const auto q = project(cam, plate.surface_point(d.col * s.plate.pitch_m + r * std::cos(th),
                                                        d.row * s.plate.pitch_m + r * std::sin(th)));
        ASSERT_TRUE(q);
        border = std::min({border, q->x() + 0.5, q->y() + 0.5, cam.width - 0.5 - q->x(), cam.height - 0.5 - q->y()});
        r_min = std::min(r_min, (*q - d.px).norm());
        r_max = std::max(r_max, (*q - d.px).norm());
      }
      if (d.whole) {
        ++whole;
        EXPECT_GE(border, reach - 1e-6) << "disc (" << d.col << ", " << d.row << ") px " << d.px.transpose() << " centre " << project(cam, plate.surface_point(d.col * s.plate.pitch_m, d.row * s.plate.pitch_m))->transpose() << " rmin " << r_min << " k " << k;
      } else {
        ++marginal;
        if (!pcc) EXPECT_LE(border, reach * r_max / r_min + 0.5) << "disc (" << d.col << ", " << d.row << ")";
      }
    }
  }
  std::printf("[          ] %d discs whole in view, %d visible but not whole\n", whole, marginal);
  EXPECT_GT(whole, 100);
  EXPECT_GT(marginal, 0);
}

namespace {
/// Per-row edge positions of a dark box edge (slanted 10 deg from the image
/// vertical) in front of a bright plane, measured from the anti-aliased
/// profile, beside the analytic positions of the projected 3D edge.
struct EdgeRows {
  std::vector<double> v, measured, measured_psf, analytic;
};

EdgeRows measure_edge(const CameraModel& cam, const RenderOptions& options) {
  const Renderer r(cam, options);
  Eigen::Isometry3d cam_from_box = Eigen::Isometry3d::Identity();
  cam_from_box.linear() = Eigen::AngleAxisd(10.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  cam_from_box.translation() << 0.005, 0.0, 0.1;
  const Scene sc = box_before_plane(cam_from_box, 0.2);
  const Box& box = sc.boxes[0];
  std::vector<float> rad;
  r.render(sc, &rad);
  // Through the optical blur too: a symmetric PSF moves no straight edge.
  cv::Mat img(cam.height, cam.width, CV_32F, rad.data()), psf;
  cv::GaussianBlur(img, psf, cv::Size(7, 7), 0.7, 0.7, cv::BORDER_REPLICATE);
  const Eigen::Vector3d P0 = box.cam_from_box * Eigen::Vector3d::Zero();
  const Eigen::Vector3d D = box.cam_from_box.linear() * Eigen::Vector3d::UnitY();
  EdgeRows e;
  for (int v = 100; v < 476; ++v) {
    // Analytic: the point of the 3D edge that projects onto this row (secant).
    double s0 = -0.01, s1 = 0.01;
    for (int it = 0; it < 60; ++it) {
      const double f0 = project(cam, P0 + s0 * D)->y() - v, f1 = project(cam, P0 + s1 * D)->y() - v;
      if (std::abs(f1 - f0) < 1e-15) break;
      const double s2 = s1 - f1 * (s1 - s0) / (f1 - f0);
      s0 = s1;
      s1 = s2;
    }
    const double u_true = project(cam, P0 + s1 * D)->x();
    // Measured: the bright plane covers x > edge, so sum of coverage = (u1 + 0.5) - edge.
    const int u0 = int(u_true) - 8, u1 = int(u_true) + 8;
    auto edge_of = [&](const float* row) {
      double cover = 0.0;
      for (int u = u0; u <= u1; ++u) cover += (row[u] - 0.2) / (0.8 - 0.2);
      return u1 + 0.5 - cover;
    };
    e.v.push_back(v);
    e.analytic.push_back(u_true);
    e.measured.push_back(edge_of(&rad[size_t(v) * cam.width]));
    e.measured_psf.push_back(edge_of(psf.ptr<float>(v)));
  }
  return e;
}

/// Largest gap between quadratic fits u(v) of two edges (the lens bends it).
double fitted_gap(const std::vector<double>& v, const std::vector<double>& a, const std::vector<double>& b) {
  Eigen::MatrixXd A(v.size(), 3);
  Eigen::VectorXd d(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    const double x = (v[i] - 288.0) / 288.0;
    A.row(long(i)) << 1.0, x, x * x;
    d(long(i)) = a[i] - b[i];
  }
  const Eigen::Vector3d c = A.colPivHouseholderQr().solve(d);
  return (A * c).cwiseAbs().maxCoeff();
}

double rms_gap(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s / double(a.size()));
}
}  // namespace

TEST(Render, AStraightEdgeIsAntiAliasedToItsAnalyticPosition) {
  const EdgeRows e = measure_edge(paper().camera, RenderOptions{});
  std::printf("edge: fitted gap %.4f px (%.4f with PSF), per-row rms %.4f px (%.4f with PSF)\n",
              fitted_gap(e.v, e.measured, e.analytic), fitted_gap(e.v, e.measured_psf, e.analytic),
              rms_gap(e.measured, e.analytic), rms_gap(e.measured_psf, e.analytic));
  // The edge a detector fits (a line, bent by the lens) is where the analytic edge is.
  EXPECT_LT(fitted_gap(e.v, e.measured, e.analytic), 0.02);
  EXPECT_LT(fitted_gap(e.v, e.measured_psf, e.analytic), 0.02);
  // Row by row, the anti-aliasing itself: 34 lattice samples give about 1/80 px rms.
  EXPECT_LT(rms_gap(e.measured, e.analytic), 0.015);
  EXPECT_LT(rms_gap(e.measured_psf, e.analytic), 0.015);
}

TEST(Render, ThePsfActsBeforePixelIntegrationSoAnEdgesProfileIsTheSameAtEverySubPixelPhase) {
  // A vertical edge (no lens distortion) at sub-pixel phases on the
  // supersampling lattice (so the box coverage is exact). A camera's pixel is
  // the scene integrated over (pixel box (x) PSF): across the edge every row
  // must be dark + step * C(u - edge) with C the CDF of box (x) Gaussian,
  // whatever the phase. A sampled Gaussian applied to the box-integrated
  // image (the renderer's former PSF, kept here as the contrast) misses this
  // by 4 % of the step, which moved edge fits by ~0.02 px.
  const CameraModel cam = CameraModel::paper(160, 120, 962.0, 0.0);
  const double sigma = 0.7, z = 0.2;
  RenderOptions with_psf;
  with_psf.psf_sigma_px = sigma;
  const Renderer r(cam, with_psf), r_box(cam);
  Imaging blur_after;  // the former way: expose() blurs the box-integrated image
  blur_after.psf_sigma_px = sigma;
  blur_after.read_noise_grey = 0.0;
  blur_after.shot_noise = false;
  blur_after.vignetting = 0.0;
  auto C = [&](double x) {  // CDF of box (x) G at x: the mean of Phi over the box
    double acc = 0.0;
    for (int j = 0; j < 200; ++j) acc += 0.5 * std::erfc(-(x - ((j + 0.5) / 200 - 0.5)) / (sigma * std::sqrt(2.0)));
    return acc / 200;
  };
  const int n = RenderOptions{}.supersamples;
  double worst = 0.0, worst_after = 0.0;
  for (int j : {0, 5, 11, 17, 23, 29}) {
    const double edge_u = 80.0 - 0.5 + double(j) / n;  // between lattice columns: exact coverage
    // The dark box face at depth z - 1 mm, covering x < edge.
    const double zb = z - 0.001, x_edge = (edge_u - cam.cx) / cam.fx * zb;
    const Scene sc = box_before_plane(facing(zb) * Eigen::Translation3d(x_edge, 0.0, 0.0), z);
    std::vector<float> rad, rad_box;
    r.render(sc, &rad);
    r_box.render(sc, &rad_box);
    cv::Mat after;
    cv::Mat(cam.height, cam.width, CV_32F, rad_box.data()).copyTo(after);
    cv::GaussianBlur(after, after, cv::Size(7, 7), sigma, sigma, cv::BORDER_REPLICATE);
    for (int v = 40; v < 80; v += 13)
      for (int u = 74; u <= 86; ++u) {
        const double model = 0.2 + 0.6 * C(u - edge_u);
        worst = std::max(worst, std::abs(rad[size_t(v * cam.width + u)] - model) / 0.6);
        worst_after = std::max(worst_after, std::abs(after.at<float>(v, u) - model) / 0.6);
      }
  }
  std::printf("edge profile vs the continuous model, worst of the step: PSF in the render %.4f, after %.4f\n",
              worst, worst_after);
  EXPECT_LT(worst, 0.001);      // measured < 1e-4
  EXPECT_GT(worst_after, 0.02);  // measured 0.04
}

// A box with rounded edges: rays through the fillet hit the cylinder of the edge (here along y,
// its axis at x = 9 mm, z = 201 mm, radius 1 mm) where the closed form puts it; rays through the
// corner that the rounding cuts away miss it; rays onto the face's flat part hit the face.
TEST(Render, RoundedBoxEdgesAreWhereTheFilletsCylinderIs) {
  const CameraModel cam = CameraModel::paper(64, 48, 400.0, 0.0);
  const Renderer r(cam);
  Scene sc;
  Box b;
  b.lo = Eigen::Vector3d(-0.010, -0.010, 0.200);
  b.hi = Eigen::Vector3d(0.010, 0.010, 0.220);
  b.edge_radius_m = 0.001;
  sc.boxes.push_back(b);
  const Eigen::Vector2d axis(0.009, 0.201);
  int fillet = 0, missed = 0;
  for (double x = 0.0080; x <= 0.01001; x += 0.00025) {
    const Eigen::Vector3d d(x, 0.0, 0.2);  // through the sharp front face's point (x, 0, 200 mm)
    const double got = r.cast(sc, {d})[0];
    // The ray s (x, 0.2) / |.| against the circle |(u, w) - axis| = r in the x-z plane.
    const Eigen::Vector2d u = Eigen::Vector2d(x, 0.2).normalized();
    const double bq = u.dot(axis), cq = axis.squaredNorm() - 1e-6, disc = bq * bq - cq;
    double want = std::numeric_limits<double>::infinity();
    if (x <= 0.009 + 1e-12) {
      want = d.norm();  // the flat part of the face
    } else if (disc >= 0.0) {
      want = bq - std::sqrt(disc);  // the fillet; the nearer root is the one in the rounded quadrant
      ++fillet;
    } else {
      ++missed;
    }
    if (std::isinf(want)) {
      EXPECT_TRUE(std::isinf(got)) << "x " << x << ": hit at " << got << " m, where the rounding cut the corner away";
    } else {
      EXPECT_NEAR(got, want, 2e-7) << "x " << x;
    }
  }
  EXPECT_GE(fillet, 2);
  EXPECT_GE(missed, 1);
  // Zero radius is the sharp box: its corner is hit.
  sc.boxes[0].edge_radius_m = 0.0;
  EXPECT_NEAR(r.cast(sc, {Eigen::Vector3d(0.00999, 0.0, 0.2)})[0], Eigen::Vector3d(0.00999, 0.0, 0.2).norm(), 1e-7);
  sc.boxes[0].edge_radius_m = 0.010;  // half the smallest extent: refused
  EXPECT_THROW(r.cast(sc, {Eigen::Vector3d(0, 0, 1)}), std::invalid_argument);
}

// The highlight on a flat face is the Blinn-Phong term of each pixel's own view direction, and the
// fillet's shading follows its normal from the face's value to the side's.
TEST(Render, SpecularHighlightAndFilletShadingFollowTheNormal) {
  const CameraModel cam = CameraModel::paper(64, 48, 60.0, 0.0);
  RenderOptions ro;
  const Renderer r(cam, ro);
  Scene sc;
  sc.lighting.to_light_in_cam = Eigen::Vector3d(0.3, -0.2, -1.0);
  sc.lighting.ambient = 0.3;
  Box b;
  b.lo = Eigen::Vector3d(-1.0, -1.0, 0.5);
  b.hi = Eigen::Vector3d(1.0, 1.0, 0.6);
  for (float& a : b.albedo) a = 0.5f;
  b.specular = 0.4;
  b.shininess = 8.0;
  sc.boxes.push_back(b);
  std::vector<float> img;
  r.render(sc, &img);
  const Eigen::Vector3d l = sc.lighting.to_light_in_cam.normalized(), n(0, 0, -1);
  const double diffuse = 0.5 * (0.3 + 0.7 * std::max(0.0, n.dot(l)));
  double worst = 0.0, lo = 1.0, hi = 0.0;
  for (int v = 4; v < 44; v += 5)
    for (int u = 4; u < 60; u += 5) {
      const Eigen::Vector3d view = -back_project_ray(cam, Eigen::Vector2d(u, v)).normalized();
      const double spec = 0.4 * std::pow(std::max(0.0, n.dot((l + view).normalized())), 8.0);
      const double got = img[size_t(v) * 64 + u];
      worst = std::max(worst, std::abs(got - std::min(1.0, diffuse + spec)));
      lo = std::min(lo, got);
      hi = std::max(hi, got);
    }
  EXPECT_LT(worst, 2e-4);
  EXPECT_GT(hi - lo, 0.05) << "no highlight across the face";

  // A fillet of 20 mm between the front face (-z) and the +x side, about 4 px wide in the image: each
  // pixel whose ray lands on it has the Lambertian radiance of the cylinder's normal there (the
  // sharp box would give the front's or the side's).
  Scene s2;
  s2.lighting = sc.lighting;
  Box e;
  e.lo = Eigen::Vector3d(-0.05, -0.05, 0.30);
  e.hi = Eigen::Vector3d(0.01, 0.05, 0.36);
  e.edge_radius_m = 0.02;
  for (float& a : e.albedo) a = 0.6f;
  s2.boxes.push_back(e);
  std::vector<float> rounded;
  r.render(s2, &rounded);
  const Eigen::Vector3d axis(0.01 - 0.02, 0.0, 0.30 + 0.02);  // the fillet's axis (along y) at y = 0
  int on_fillet = 0;
  double worst_fillet = 0.0;
  for (int u = 0; u < 64; ++u) {
    const Eigen::Vector3d d = back_project_ray(cam, Eigen::Vector2d(u, 23.5));
    const double t = r.cast(s2, {d})[0];
    if (!std::isfinite(t)) continue;
    const Eigen::Vector3d p = t * d.normalized();
    if (!(p.x() > axis.x() + 1e-4 && p.z() < axis.z() - 1e-4)) continue;
    // Not a pixel on the silhouette, which the background shares.
    if (!std::isfinite(r.cast(s2, {back_project_ray(cam, Eigen::Vector2d(u + 1, 23.5))})[0])) continue;
    ++on_fillet;
    const Eigen::Vector3d nn = Eigen::Vector3d(p.x() - axis.x(), 0.0, p.z() - axis.z()).normalized();
    const double want = 0.6 * (0.3 + 0.7 * std::max(0.0, nn.dot(l)));
    // Rows 23 and 24 straddle y = 0 symmetrically; their mean is the value at 23.5.
    const double got = 0.5 * (rounded[size_t(23) * 64 + u] + rounded[size_t(24) * 64 + u]);
    worst_fillet = std::max(worst_fillet, std::abs(got - want));
  }
  std::printf("fillet: %d pixels of a 20 mm fillet, worst %.4f from the normal's Lambertian\n", on_fillet,
              worst_fillet);
  EXPECT_GE(on_fillet, 3);
  EXPECT_LT(worst_fillet, 0.01);
}

TEST(Render, MoreSupersamplesResolveEdgesFiner) {
  RenderOptions coarse;
  coarse.supersamples = 13;
  const EdgeRows a = measure_edge(paper().camera, coarse);
  const EdgeRows b = measure_edge(paper().camera, RenderOptions{});
  EXPECT_LT(rms_gap(b.measured, b.analytic), 0.6 * rms_gap(a.measured, a.analytic));
  RenderOptions bad;
  bad.supersamples = 30;
  EXPECT_THROW(Renderer(paper().camera, bad), std::invalid_argument);
}

// An edge aligned with the pixel grid falls at the same sub-pixel phase in every row, so the
// lattice's error in its coverage does not average out along it, and a line fitted to the edge keeps
// it. A vertical box edge (no lens distortion) at seeded random phases: its position from the
// coverage of one row against the analytic one. At the renderer's default lattice (34) the worst is
// near 1/(2 N) = 0.015 px, as large as a fingertip edge's Cramér-Rao bound on the scenarios
// (0.008-0.01 px at the paper's noise over a 100 px stretch, docs/crb.md); the corner evaluation
// evaluations render with sim::kEvaluationSupersamples (233), which leaves a few thousandths.
TEST(Render, AnEdgeAlignedWithThePixelGridIsAsExactAsTheLattice) {
  const CameraModel cam = CameraModel::paper(64, 16, 962.0, 0.0);
  const double z = 0.2;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> phase(0.0, 1.0);
  std::vector<double> phases(40);
  for (double& p : phases) p = phase(rng);
  auto worst_offset = [&](int supersamples) {
    RenderOptions o;
    o.supersamples = supersamples;
    const Renderer r(cam, o);
    double worst = 0.0;
    for (const double p : phases) {
      const double edge_u = 31.5 + p;  // the box covers u < edge_u
      const double zb = z - 0.001;
      const Scene sc =
          box_before_plane(facing(zb) * Eigen::Translation3d((edge_u - cam.cx) / cam.fx * zb, 0.0, 0.0), z);
      std::vector<float> rad;
      r.render(sc, &rad);
      // The bright plane covers u > edge_u: the coverage summed over the row's pixels 24..40 is
      // (40 + 0.5) - edge_u.
      const float* row = &rad[size_t(8 * cam.width)];
      double cover = 0.0;
      for (int u = 24; u <= 40; ++u) cover += (row[u] - 0.2) / (0.8 - 0.2);
      worst = std::max(worst, std::abs(40.5 - cover - edge_u));
    }
    return worst;
  };
  const double coarse = worst_offset(RenderOptions{}.supersamples),
               fine = worst_offset(kEvaluationSupersamples);
  std::printf("[          ] an edge along the pixel grid, worst offset over 40 phases: %.4f px at %d "
              "samples, %.4f px at %d\n",
              coarse, RenderOptions{}.supersamples, fine, kEvaluationSupersamples);
  EXPECT_GT(coarse, 0.008);  // 1/(2 N) = 0.0147 for N = 34
  EXPECT_LT(fine, 0.003);    // 1/(2 N) = 0.0021 for N = 233
}

TEST(Render, DiscEllipseCentreIsOffTheProjectedCentreAsPerspectivePredicts) {
  // No lens distortion here so that the image of the circle is exactly a conic.
  CameraModel cam = CameraModel::paper(768, 576, 962.0, 0.0);
  const Renderer r(cam);
  Plane plate;
  plate.cam_from_plane = Eigen::Isometry3d::Identity();
  plate.cam_from_plane.linear() = Eigen::AngleAxisd(0.9, Eigen::Vector3d::UnitX()).toRotationMatrix();
  plate.cam_from_plane.translation() << 0.01, -0.005, 0.1;
  plate.material.kind = PlaneMaterial::Kind::kDiscGrid;
  plate.material.albedo = 0.8f;
  plate.material.disc_albedo = 0.1f;
  plate.material.cols = plate.material.rows = 1;
  plate.material.disc_radius = 0.008;
  plate.material.pitch = 0.05;  // one disc; the grid's cells are a pitch wide
  Scene sc;
  sc.lighting.ambient = 1.0;
  sc.planes.push_back(plate);
  std::vector<float> rad;
  r.render(sc, &rad);
  // Area centroid of the dark blob (coverage-weighted).
  double sw = 0, su = 0, sv = 0;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const double w = (0.8 - rad[size_t(v) * cam.width + u]) / 0.7;
      sw += w;
      su += w * u;
      sv += w * v;
    }
  const Eigen::Vector2d centroid(su / sw, sv / sw);
  // The image conic of the circle: C = H^-T diag(1, 1, -r^2) H^-1, H = K [r1 r2 t].
  Eigen::Matrix3d K;
  K << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1;
  Eigen::Matrix3d H;
  H << plate.cam_from_plane.linear().col(0), plate.cam_from_plane.linear().col(1), plate.cam_from_plane.translation();
  H = K * H;
  const Eigen::Matrix3d Hi = H.inverse();
  const Eigen::Matrix3d C = Hi.transpose() * Eigen::Vector3d(1, 1, -0.008 * 0.008).asDiagonal() * Hi;
  const Eigen::Vector2d conic_centre = -C.topLeftCorner<2, 2>().inverse() * C.topRightCorner<2, 1>();
  const Eigen::Vector2d projected = *project(cam, plate.cam_from_plane.translation());
  std::printf("disc: centroid - conic centre %.4f px, projected centre - conic centre %.3f px\n",
              (centroid - conic_centre).norm(), (projected - conic_centre).norm());
  EXPECT_LT((centroid - conic_centre).norm(), 0.02);
  EXPECT_GT((projected - conic_centre).norm(), 0.5);  // the bias a detector must correct
}

TEST(Render, NoiseStatisticsMatchTheConfiguration) {
  const CameraModel cam = paper().camera;
  const Renderer r(cam);
  Scene sc;
  sc.lighting.ambient = 1.0;
  sc.planes.push_back(uniform_plane(facing(0.2), 0.5f));
  std::vector<float> rad;
  r.render(sc, &rad);
  Imaging im = paper().imaging;
  im.vignetting = 0.0;
  im.psf_sigma_px = 0.0;
  for (bool shot : {true, false}) {
    im.shot_noise = shot;
    const cv::Mat img = expose(cam, rad, im, 42);
    cv::Scalar mean, std;
    cv::meanStdDev(img, mean, std);
    const double g = expected_grey(im, 0.5);
    EXPECT_NEAR(mean[0], g, 0.05);
    const double var = noise_variance(im, g) + 1.0 / 12.0;  // + uniform quantisation
    EXPECT_NEAR(std[0] * std[0] / var, 1.0, 0.03) << "shot noise " << shot;
  }
  // Vignetting darkens the corners by the configured fraction.
  im.vignetting = 0.15;
  im.read_noise_grey = 0.0;
  im.shot_noise = false;
  const cv::Mat img = expose(cam, rad, im, 1);
  const double centre = img.at<std::uint8_t>(288, 384), corner = img.at<std::uint8_t>(0, 0);
  EXPECT_NEAR((corner - im.offset_grey) / (centre - im.offset_grey), 0.85, 0.01);
}

// The table top's texture contrast (scene.table_texture): 0 renders a plain table, and any other
// value scales the same pattern's deviation from 1, so a row can tell the texture's share of an error.
TEST(Render, TheTableTexturesContrastScalesOnePattern) {
  const auto base = make_table_texture(9, 64), plain = make_table_texture(9, 64, 0.0),
             strong = make_table_texture(9, 64, 2.0);
  double spread = 0.0;
  for (size_t i = 0; i < base->values.size(); ++i) {
    EXPECT_FLOAT_EQ(plain->values[i], 1.0f);
    EXPECT_NEAR(strong->values[i] - 1.0f, 2.0f * (base->values[i] - 1.0f), 1e-5f);
    spread = std::max(spread, std::abs(double(base->values[i]) - 1.0));
  }
  EXPECT_GT(spread, 0.1);  // the default is a texture
  EXPECT_THROW(make_table_texture(9, 64, -0.5), std::invalid_argument);
  EXPECT_THROW(make_table_texture(9, 64, 3.5), std::invalid_argument);
}

TEST(Render, SameSeedSameBytesOtherSeedOtherBytes) {
  const SelfViewSimulator sim(paper());
  std::mt19937_64 a(9), b(9), c(10);
  const cv::Mat x = sim.render(sim.random_pcc_shot(a)).image;
  const cv::Mat y = sim.render(sim.random_pcc_shot(b)).image;
  const cv::Mat z = sim.render(sim.random_pcc_shot(c)).image;
  ASSERT_EQ(x.size(), y.size());
  EXPECT_EQ(cv::norm(x, y, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(x, z, cv::NORM_INF), 0.0);
}

TEST(Render, OccludedAndOutOfViewCornersAreNotVisible) {
  Scenario s = paper();
  // A block standing over the inner right back corner hides it.
  s.scene.object = true;
  s.scene.object_size_m << 0.01, 0.01, 0.03;
  s.scene.object_centre_in_gripper_m << 0.018, 0.004, -0.016;
  SelfViewSimulator sim(s);
  FrameTruth t = sim.truth(sim.online_shot(1));
  for (const auto& c : t.corners) EXPECT_EQ(c.visible, c.name != "inner_right_back") << c.name;
  // A camera turned far to the left (about -y) loses the right fingertip corners.
  Disturbance d;
  d.cam_new_from_cam = disturbance_cam_new_from_cam(Eigen::Vector3d::UnitY(), Eigen::Vector3d::Zero(), -0.3);
  t = sim.truth(sim.online_shot(1, d));
  for (const auto& c : t.corners)
    if (c.name.find("right") != std::string::npos) {
      EXPECT_FALSE(c.visible) << c.name;
    }
}

TEST(Render, FingertipEdgeContrastIsThatOfAnIndustrialCcd) {
  // 50-120 grey levels between each visible finger face and what lies beside
  // it at the fingertip (plate board in the PCC image, table on-line).
  const Scenario& s = paper();
  const Eigen::Vector3d l = s.scene.to_light_in_cam.normalized();
  const auto grey = [&](double albedo, const Eigen::Vector3d& n_in_cam) {
    return s.imaging.gain_grey * albedo * (s.scene.ambient + (1 - s.scene.ambient) * std::max(0.0, n_in_cam.dot(l)));
  };
  const Eigen::Matrix3d R = s.mount.cam_from_gripper().linear();
  const double plate = grey(s.scene.plate_albedo, R * -Eigen::Vector3d::UnitZ());
  const double table = grey(s.scene.table_albedo, R * -Eigen::Vector3d::UnitZ());
  for (const Eigen::Vector3d& n : {Eigen::Vector3d(-Eigen::Vector3d::UnitY()), Eigen::Vector3d(Eigen::Vector3d::UnitX()),
                                   Eigen::Vector3d(-Eigen::Vector3d::UnitX())}) {
    const double finger = grey(s.scene.finger_albedo, R * n);
    EXPECT_GE(plate - finger, 50.0) << n.transpose();
    EXPECT_LE(plate - finger, 120.0) << n.transpose();
    EXPECT_GE(table - finger, 50.0) << n.transpose();
    EXPECT_LE(table - finger, 120.0) << n.transpose();
  }
}

TEST(Cli, RenderWritesPngsAndGroundTruth) {
  namespace fs = std::filesystem;
  const fs::path dir = selfview::test::fresh_test_dir("selfview_render");
  const std::string cmd = std::string(SELFVIEW_CLI) + " render " + kPaper +
                          " --kind online --case table2 --sequence --count 2 --out " + dir.string() + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const cv::Mat img = cv::imread((dir / "online_0001.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.type(), CV_8UC1);
  EXPECT_EQ(img.cols, 768);
  std::ifstream in(dir / "online_0001.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["image"], "online_0001.png");
  EXPECT_EQ(j["cam_from_gripper"].size(), 4u);
  EXPECT_TRUE(j["cam_from_plate"].is_null());
  EXPECT_EQ(j["corners"].size(), 6u);
  EXPECT_EQ(j["corners"]["inner_left_front"]["px"].size(), 2u);
  EXPECT_EQ(j["disturbance"]["case"], "table2");
  // The sequence ramps from no disturbance to the full one.
  std::ifstream first(dir / "online_0000.json");
  EXPECT_EQ(nlohmann::json::parse(first)["disturbance"]["angle_rad"], 0.0);
  EXPECT_GT(std::abs(j["disturbance"]["angle_rad"].get<double>()), 0.03);
  // Bad input: an unknown case is named.
  const std::string bad = std::string(SELFVIEW_CLI) + " render " + kPaper + " --case nope --out " +
                          dir.string() + " 2> " + (dir / "err.txt").string();
  EXPECT_NE(std::system(bad.c_str()), 0);
  std::ifstream e(dir / "err.txt");
  EXPECT_NE(std::string(std::istreambuf_iterator<char>(e), {}).find("'nope'"), std::string::npos);
}
