// Off-line calibration: Jacobians, camera calibration against
// OpenCV and ViSP on the same detections, OpenCV's sample chessboard images,
// the CLI end to end on rendered images, bad inputs, and a short accuracy run.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <visp3/vision/vpCalibration.h>

#include "../src/calib/costs.h"
#include "paper_scenario.h"
#include "selfview/calib/camera_calib.h"
#include "selfview/calib/files.h"
#include "selfview/calib/hand_eye.h"
#include "selfview/detect/plate.h"
#include "selfview/sim/self_viewing.h"
#include "test_files.h"

using namespace selfview;
using namespace selfview::calib;
namespace fs = std::filesystem;

namespace {

const Scenario& paper() { return test::paper_scenario(); }

detect::PlatePattern paper_plate() { return detect::PlatePattern::parse("circles:8x8:0.01:0.005"); }


/// Rendered plate-only views of the paper scenario, detected (lens known).
const std::vector<PlateView>& rendered_views() {
  static const std::vector<PlateView> views = [] {
    const sim::SelfViewSimulator sim(paper());
    std::mt19937_64 rng(515);
    std::vector<PlateView> v;
    for (int k = 0; k < 6; ++k) {
      const auto f = sim.render(sim.random_plate_shot(rng));
      const auto d = detect::detect_plate(f.image, paper_plate(), {}, &paper().camera);
      if (d.ok()) v.push_back(plate_view(d, paper_plate(), "view" + std::to_string(k)));
    }
    return v;
  }();
  return views;
}

std::string cli() { return SELFVIEW_CLI; }
int run(const std::string& args, const std::string& err_file = "/dev/null") {
  return std::system((cli() + " " + args + " > /dev/null 2> " + err_file).c_str());
}
std::string read(const std::string& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

// ---------------------------------------------------------------- Jacobians
TEST(CalibJacobians, ReprojectMatchesFiniteDifferences) {
  Eigen::Matrix<double, 5, 1> q;
  q << 960.0, 955.0, 380.0, 290.0, 0.18;
  Vector6d pose;
  pose << 0.2, -0.3, 0.1, 0.01, -0.02, 0.12;
  const Eigen::Vector3d p(0.02, 0.03, 0.0);
  Eigen::Matrix<double, 2, 5> dq;
  Eigen::Matrix<double, 2, 6> dpose;
  Matrix23d dp;
  const auto px = reproject(q, 768, 576, pose, p, &dq, &dpose, &dp);
  ASSERT_TRUE(px);
  for (int k = 0; k < 5; ++k) {
    const double h = k == 4 ? 1e-6 : 1e-4;
    auto qp = q, qm = q;
    qp(k) += h;
    qm(k) -= h;
    const Eigen::Vector2d num = (*reproject(qp, 768, 576, pose, p) - *reproject(qm, 768, 576, pose, p)) / (2 * h);
    EXPECT_LT((num - dq.col(k)).norm(), 1e-5 * (1 + dq.col(k).norm())) << "q " << k;
  }
  for (int k = 0; k < 6; ++k) {
    const double h = 1e-7;
    Vector6d pp = pose, pm = pose;
    pp(k) += h;
    pm(k) -= h;
    const Eigen::Vector2d num = (*reproject(q, 768, 576, pp, p) - *reproject(q, 768, 576, pm, p)) / (2 * h);
    EXPECT_LT((num - dpose.col(k)).norm(), 1e-4 * (1 + dpose.col(k).norm())) << "pose " << k;
  }
  for (int k = 0; k < 3; ++k) {
    const double h = 1e-7;
    const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(k);
    const Eigen::Vector2d num = (*reproject(q, 768, 576, pose, p + e) - *reproject(q, 768, 576, pose, p - e)) / (2 * h);
    EXPECT_LT((num - dp.col(k)).norm(), 1e-4 * (1 + dp.col(k).norm())) << "point " << k;
  }
}

TEST(CalibJacobians, CostFunctionsMatchFiniteDifferences) {
  // The Ceres costs as used (aspect tied, weights, rectangle half sides).
  double q[5] = {960.0, 960.0, 383.5, 287.5, 0.17};
  double pose[6] = {0.6, 0.05, -0.1, 0.002, -0.003, 0.1};
  double g[3] = {0.2, 0.003, -0.002};
  double ab[2] = {0.025, 0.008};
  // A corner's full 2x2 weight (its own covariance), not only a scalar sigma.
  Eigen::Matrix2d corner_cov;
  corner_cov << 0.004, -0.0015, -0.0015, 0.0012;
  const Eigen::Matrix2d sqrt_info = Eigen::Matrix2d(corner_cov.llt().matrixL()).inverse();
  const PlanarPointCost planar(768, 576, Eigen::Vector3d(0.025, -0.008, 0.0), Eigen::Vector2d(1, -1),
                               Eigen::Vector2d(400, 300), 1.0, sqrt_info);
  const ReprojectionCost disc(768, 576, Eigen::Vector3d(0.01, 0.02, 0.0), Eigen::Vector2d(380, 250), 1.0, 0.01);
  std::vector<double*> blocks = {q, pose, g, ab};
  const std::vector<int> sizes = {5, 6, 3, 2};
  for (int which = 0; which < 2; ++which) {
    const ceres::CostFunction& c = which == 0 ? static_cast<const ceres::CostFunction&>(planar) : disc;
    const int nb = which == 0 ? 4 : 2;
    std::vector<std::vector<double>> J(static_cast<size_t>(nb), std::vector<double>());
    std::vector<double*> jp;
    for (int b = 0; b < nb; ++b) {
      J[size_t(b)].resize(size_t(2 * sizes[size_t(b)]));
      jp.push_back(J[size_t(b)].data());
    }
    double r[2];
    ASSERT_TRUE(c.Evaluate(blocks.data(), r, jp.data()));
    if (which == 0) {  // the whitened residual's squared norm is the Mahalanobis distance
      double r0[2];
      ASSERT_TRUE(PlanarPointCost(768, 576, Eigen::Vector3d(0.025, -0.008, 0.0), Eigen::Vector2d(1, -1),
                                  Eigen::Vector2d(400, 300), 1.0, 1.0)
                      .Evaluate(blocks.data(), r0, nullptr));
      const Eigen::Vector2d d(r0[0], r0[1]);
      EXPECT_NEAR(Eigen::Vector2d(r[0], r[1]).squaredNorm(), d.dot(corner_cov.inverse() * d), 1e-9 * d.squaredNorm() / 1e-3);
    }
    for (int b = 0; b < nb; ++b) {
      for (int k = 0; k < sizes[size_t(b)]; ++k) {
        if (b == 0 && k == 1) continue;  // fy is tied to fx
        const double x0 = blocks[size_t(b)][k];
        const double h = std::max(1e-7, 1e-7 * std::abs(x0));
        double rp[2], rm[2];
        blocks[size_t(b)][k] = x0 + h;
        ASSERT_TRUE(c.Evaluate(blocks.data(), rp, nullptr));
        blocks[size_t(b)][k] = x0 - h;
        ASSERT_TRUE(c.Evaluate(blocks.data(), rm, nullptr));
        blocks[size_t(b)][k] = x0;
        for (int i = 0; i < 2; ++i) {
          const double num = (rp[i] - rm[i]) / (2 * h);
          const double an = J[size_t(b)][size_t(i * sizes[size_t(b)] + k)];
          EXPECT_NEAR(an, num, 1e-4 * (1 + std::abs(num))) << "cost " << which << " block " << b << " param " << k;
        }
      }
    }
  }
}

TEST(CalibJacobians, RightJacobianOfSo3) {
  const Eigen::Vector3d w(0.4, -0.7, 0.2), d(1e-6, -2e-6, 1.5e-6);
  const Eigen::Matrix3d lhs = so3_exp(w + d);
  const Eigen::Matrix3d rhs = so3_exp(w) * so3_exp(so3_right_jacobian(w) * d);
  EXPECT_LT((lhs - rhs).norm(), 1e-11);
}

// ---------------------------------------------------------------- camera calibration
TEST(CameraCalib, NoiseFreeSyntheticViewsRecoverTheCamera) {
  CameraModel truth = CameraModel::paper(768, 576, 962.0, 1.9e-7);
  truth.fy = 958.0;
  truth.cx = 380.0;
  truth.cy = 291.0;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<PlateView> views;
  for (int k = 0; k < 5; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = so3_exp(Eigen::Vector3d(0.4 * u(rng), 0.4 * u(rng), 0.3 * u(rng)));
    T.translation() = Eigen::Vector3d(0.005 * u(rng), 0.005 * u(rng), 0.13) - T.linear() * Eigen::Vector3d(0.035, 0.035, 0);
    PlateView v;
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 8; ++j) {
        const Eigen::Vector3d p(0.01 * i, 0.01 * j, 0);
        const auto px = project(truth, T * p);
        ASSERT_TRUE(px);
        v.plate_points.push_back(p);
        v.pixels.push_back(*px);
      }
    views.push_back(v);
  }
  const auto r = calibrate_camera(views, 768, 576);
  EXPECT_NEAR(r.camera.fx, truth.fx, 1e-6);
  EXPECT_NEAR(r.camera.fy, truth.fy, 1e-6);
  EXPECT_NEAR(r.camera.cx, truth.cx, 1e-6);
  EXPECT_NEAR(r.camera.cy, truth.cy, 1e-6);
  EXPECT_NEAR(r.camera.kdu, truth.kdu, 1e-9);
  EXPECT_LT(r.rms_px, 1e-8);
  // One view: the paper's model, principal point and aspect fixed.
  CameraCalibOptions one;
  one.start = truth;
  one.start.fx = one.start.fy = 900.0;  // aspect 1 held, as the single view needs
  one.start.kdu = 0.0;
  CameraModel square = truth;
  square.fy = square.fx;
  std::vector<PlateView> single = {views[0]};
  for (size_t k = 0; k < single[0].pixels.size(); ++k)
    single[0].pixels[k] = *project(square, r.cam_from_plate[0] * single[0].plate_points[k]);
  const auto r1 = calibrate_camera(single, 768, 576, one);
  EXPECT_NEAR(r1.camera.fx, square.fx, 1e-5);
  EXPECT_NEAR(r1.camera.kdu, square.kdu, 1e-8);
  EXPECT_EQ(r1.camera.cx, truth.cx);
  EXPECT_EQ(r1.std.count("cx"), 0u);
}

TEST(CameraCalib, SingleViewFocalExcessInflatesOnlyWhatMovesWithF) {
  // A tilted single view with seeded white noise; the focal excess k must
  // multiply f's variance by 1 + k and leave the covariance given f alone.
  const CameraModel truth = CameraModel::paper(768, 576, 962.0, 1.9e-7);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = so3_exp(Eigen::Vector3d(0.55, 0.05, 0.1));
  T.translation() = Eigen::Vector3d(0.0, 0.0, 0.12) - T.linear() * Eigen::Vector3d(0.035, 0.035, 0);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 0.01);
  PlateView v;
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j) {
      const Eigen::Vector3d p(0.01 * i, 0.01 * j, 0);
      v.plate_points.push_back(p);
      v.pixels.push_back(*project(truth, T * p) + Eigen::Vector2d(noise(rng), noise(rng)));
    }
  CameraCalibOptions o;
  o.start = truth;
  const auto white = calibrate_camera({v}, 768, 576, o);
  o.focal_excess_variance = 0.6;
  const auto excess = calibrate_camera({v}, 768, 576, o);
  EXPECT_DOUBLE_EQ(excess.camera.fx, white.camera.fx);  // the estimate is the same
  const auto& A = white.first_view_covariance;
  const auto& B = excess.first_view_covariance;
  EXPECT_NEAR(B(0, 0), 1.6 * A(0, 0), 1e-9 * A(0, 0));
  EXPECT_NEAR(excess.std.at("fx"), std::sqrt(1.6) * white.std.at("fx"), 1e-9);
  const Eigen::Matrix<double, 11, 11> given_f_a = A - A.col(0) * A.row(0) / A(0, 0);
  const Eigen::Matrix<double, 11, 11> given_f_b = B - B.col(0) * B.row(0) / B(0, 0);
  EXPECT_LT((given_f_a - given_f_b).norm(), 1e-9 * A.norm());
  // The pose's depth moves with f in a single view: it gains variance too.
  EXPECT_GT(excess.pose_covariance[0](5, 5), 1.2 * white.pose_covariance[0](5, 5));
}

TEST(CameraCalib, AgreesWithOpenCvAndVispOnTheSameDetections) {
  const auto& views = rendered_views();
  ASSERT_GE(views.size(), 5u);
  const auto ours = calibrate_camera(views, 768, 576);
  // OpenCV, one radial coefficient (its direction is ideal -> distorted, so k1 ~ -kdu).
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (const auto& v : views) {
    obj.emplace_back();
    img.emplace_back();
    for (size_t k = 0; k < v.pixels.size(); ++k) {
      obj.back().emplace_back(float(v.plate_points[k].x()), float(v.plate_points[k].y()), 0.f);
      img.back().emplace_back(float(v.pixels[k].x()), float(v.pixels[k].y()));
    }
  }
  cv::Mat K = (cv::Mat_<double>(3, 3) << 1000, 0, 383.5, 0, 1000, 287.5, 0, 0, 1), dist = cv::Mat::zeros(5, 1, CV_64F);
  std::vector<cv::Mat> rv, tv;
  const double cv_rms = cv::calibrateCamera(
      obj, img, cv::Size(768, 576), K, dist, rv, tv,
      cv::CALIB_USE_INTRINSIC_GUESS | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3 | cv::CALIB_ZERO_TANGENT_DIST,
      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
  // ViSP, virtual visual servoing with distortion: its kdu is our kdu.
  vpCameraParameters vcam;
  vcam.initPersProjWithoutDistortion(1000, 1000, 383.5, 287.5);
  std::vector<vpCalibration> table;
  for (const auto& v : views) {
    vpCalibration c;
    c.clearPoint();
    for (size_t k = 0; k < v.pixels.size(); ++k) {
      vpImagePoint ip(v.pixels[k].y(), v.pixels[k].x());
      c.addPoint(v.plate_points[k].x(), v.plate_points[k].y(), v.plate_points[k].z(), ip);
    }
    vpHomogeneousMatrix cMo;
    ASSERT_EQ(c.computeCalibration(vpCalibration::CALIB_VIRTUAL_VS, cMo, vcam, false), 0);
    table.push_back(c);
  }
  double visp_err = 0.0;
  ASSERT_EQ(vpCalibration::computeCalibrationMulti(vpCalibration::CALIB_VIRTUAL_VS_DIST, table, vcam, visp_err, false), 0);
  const Scenario& s = paper();
  const double sf = ours.std.at("fx"), sc = ours.std.at("cx");
  std::printf("ours:   fx %.3f fy %.3f cx %.3f cy %.3f kdu %.5f rms %.4f (std fx %.3f cx %.3f kdu %.5f)\n",
              ours.camera.fx, ours.camera.fy, ours.camera.cx, ours.camera.cy, ours.camera.kdu, ours.rms_px, sf, sc,
              ours.std.at("kdu"));
  std::printf("opencv: fx %.3f fy %.3f cx %.3f cy %.3f k1 %.5f rms %.4f\n", K.at<double>(0, 0), K.at<double>(1, 1),
              K.at<double>(0, 2), K.at<double>(1, 2), dist.at<double>(0), cv_rms);
  std::printf("visp:   fx %.3f fy %.3f cx %.3f cy %.3f kdu %.5f kud %.5f\n", vcam.get_px(), vcam.get_py(),
              vcam.get_u0(), vcam.get_v0(), vcam.get_kdu(), vcam.get_kud());
  // Ours is right within its standard deviations.
  EXPECT_NEAR(ours.camera.fx, s.camera.fx, 5 * sf);
  EXPECT_NEAR(ours.camera.cx, s.camera.cx, 5 * sc);
  EXPECT_NEAR(ours.camera.kdu, s.camera.kdu, 5 * ours.std.at("kdu"));
  // OpenCV's one radial term distorts in the other direction (ideal -> distorted): with the paper's
  // strong kappa it cannot follow the lens exactly, fits worse and its f is off by about 0.1 %.
  EXPECT_LE(ours.rms_px, 1.02 * cv_rms);
  EXPECT_NEAR(K.at<double>(0, 0), ours.camera.fx, 1.5);
  EXPECT_NEAR(K.at<double>(0, 2), ours.camera.cx, 0.5);
  EXPECT_NEAR(K.at<double>(1, 2), ours.camera.cy, 0.5);
  EXPECT_NEAR(-dist.at<double>(0), ours.camera.kdu, 0.02);
  // ViSP minimises in both directions at once; its kdu is our kappa in normalised units.
  EXPECT_NEAR(vcam.get_px(), ours.camera.fx, 0.5);
  EXPECT_NEAR(vcam.get_u0(), ours.camera.cx, 0.5);
  EXPECT_NEAR(vcam.get_v0(), ours.camera.cy, 0.5);
  EXPECT_NEAR(vcam.get_kdu(), ours.camera.kdu, 0.01);
}

TEST(CameraCalib, OpenCvSampleChessboardsAsWellAsOpenCv) {
  // Debian's opencv-doc (scripts/lib.sh installs it): examples/data/left01..14.jpg, 9x6 inner corners.
  const fs::path dir = "/usr/share/doc/opencv-doc/examples/data";
  std::vector<std::string> images;
  for (int i = 1; i <= 14; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "left%02d.jpg", i);
    if (fs::exists(dir / name)) images.push_back((dir / name).string());
  }
  ASSERT_GE(images.size(), 10u) << "OpenCV's sample images are missing: apt-get install opencv-doc";
  const fs::path out = selfview::test::fresh_test_dir("opencv_sample");
  std::string args = "calibrate-camera --pattern chessboard:9x6:0.025 --out " + (out / "camera.yaml").string() +
                     " --json " + (out / "camera.json").string();
  for (const auto& i : images) args += " " + i;
  ASSERT_EQ(run(args), 0);
  const auto j = nlohmann::json::parse(read((out / "camera.json").string()));
  // OpenCV on the same images and the same corner detections.
  const detect::PlatePattern p = detect::PlatePattern::parse("chessboard:9x6:0.025");
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  cv::Size size;
  for (const auto& i : images) {
    const cv::Mat g = cv::imread(i, cv::IMREAD_GRAYSCALE);
    size = g.size();
    const auto d = detect::detect_plate(g, p);
    ASSERT_TRUE(d.ok()) << i;
    obj.emplace_back();
    img.emplace_back();
    for (const auto& q : d.points) {
      obj.back().emplace_back(float(q.index.x() * p.pitch_m), float(q.index.y() * p.pitch_m), 0.f);
      img.back().emplace_back(float(q.px.x()), float(q.px.y()));
    }
  }
  cv::Mat K, dist;
  std::vector<cv::Mat> rv, tv;
  const double cv_rms = cv::calibrateCamera(obj, img, size, K, dist, rv, tv,
                                            cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3 | cv::CALIB_ZERO_TANGENT_DIST);
  std::printf("OpenCV samples: ours rms %.4f px (f %.2f, %.2f, c %.2f, %.2f, kdu %.4f); OpenCV k1-only rms %.4f px "
              "(f %.2f, %.2f, c %.2f, %.2f, k1 %.4f)\n",
              j["rms_px"].get<double>(), j["fx"].get<double>(), j["fy"].get<double>(), j["cx"].get<double>(),
              j["cy"].get<double>(), j["kdu"].get<double>(), cv_rms, K.at<double>(0, 0), K.at<double>(1, 1),
              K.at<double>(0, 2), K.at<double>(1, 2), dist.at<double>(0));
  EXPECT_EQ(j["views"].get<int>(), int(images.size()));
  EXPECT_LE(j["rms_px"].get<double>(), 1.1 * cv_rms);
  EXPECT_NEAR(j["fx"].get<double>(), K.at<double>(0, 0), 0.02 * K.at<double>(0, 0));
  const CameraFile cf = load_camera_file((out / "camera.yaml").string());
  EXPECT_EQ(cf.per_view.size(), images.size());
}

// ---------------------------------------------------------------- end to end
TEST(CalibCli, RenderCalibrateCameraThenHandEyeMatchesTheTruth) {
  const fs::path dir = selfview::test::fresh_test_dir("calib_e2e");
  const std::string scen = test::paper_scenario_path();
  ASSERT_EQ(run("render " + scen + " --kind plate --count 5 --seed 11 --out " + (dir / "plate").string()), 0);
  ASSERT_EQ(run("render " + scen + " --kind pcc --count 1 --seed 12 --out " + (dir / "pcc").string()), 0);
  ASSERT_EQ(run("export-config " + scen + " --out " + (dir / "cfg").string()), 0);
  std::string imgs;
  for (int k = 0; k < 5; ++k) imgs += " " + (dir / "plate" / ("plate_000" + std::to_string(k) + ".png")).string();
  const std::string cam = (dir / "camera.yaml").string();
  ASSERT_EQ(run("calibrate-camera --pattern circles:8x8:0.01:0.005 --out " + cam + imgs), 0);
  const CameraFile cf = load_camera_file(cam);
  EXPECT_EQ(cf.views, 5);
  EXPECT_NEAR(cf.camera.fx, paper().camera.fx, 5 * cf.std.at("fx"));
  EXPECT_LT(cf.rms_px, 0.05);
  ASSERT_TRUE(cf.covariance);

  const std::string he = (dir / "hand_eye.yaml").string(), js = (dir / "hand_eye.json").string();
  const std::string png = (dir / "debug.png").string(), pcc = (dir / "pcc" / "pcc_0000.png").string();
  ASSERT_EQ(run("calibrate-hand-eye --camera " + cam + " --plate circles:8x8:0.01:0.005 --gripper " +
                (dir / "cfg" / "gripper.yaml").string() + " " + pcc + " --out " + he + " --json " + js +
                " --debug-image " + png),
            0);
  const HandEyeFile h = load_hand_eye_file(he);
  const auto truth = nlohmann::json::parse(read((dir / "pcc" / "pcc_0000.json").string()));
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = truth["cam_from_gripper"][size_t(r)][size_t(c)].get<double>();
  Eigen::Isometry3d Tt;
  Tt.matrix() = T;
  const Eigen::Vector3d err = h.cam_from_gripper.translation() - Tt.translation();
  const Eigen::Vector3d sd = h.tcp_covariance_m2.diagonal().cwiseSqrt();
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(std::abs(err(k)), 5e-5) << "axis " << k;  // 0.05 mm
    EXPECT_LT(std::abs(err(k)), 5 * sd(k)) << "axis " << k;
    EXPECT_GT(sd(k), 1e-7);
  }
  EXPECT_LT(rotation_angle(h.cam_from_gripper.linear() * Tt.linear().transpose()) * 180 / M_PI, 0.02);
  EXPECT_EQ(h.method, "joint");
  EXPECT_GE(h.gripper_points.size(), 2u);
  const auto j = nlohmann::json::parse(read(js));
  EXPECT_TRUE(j.contains("sequential") && j.contains("joint"));
  EXPECT_FALSE(cv::imread(png).empty());

  // Gripper coordinates inferred from the rectangle (names only), and the single-image mode.
  GripperFile names;
  names.fingers = paper().fingers;
  names.nominal_cam_from_gripper = paper().mount.cam_from_gripper();
  for (const auto& g : paper().gripper_points) names.corners.push_back(g.name);
  const std::string gn = (dir / "gripper_names.yaml").string();
  save_gripper_file(gn, names);
  const std::string he2 = (dir / "hand_eye_inferred.yaml").string();
  ASSERT_EQ(run("calibrate-hand-eye --single-image --camera " + (dir / "cfg" / "camera.yaml").string() +
                " --plate circles:8x8:0.01:0.005 --gripper " + gn + " " + pcc + " --out " + he2),
            0);
  const HandEyeFile h2 = load_hand_eye_file(he2);
  ASSERT_TRUE(h2.camera);
  const Eigen::Vector3d err2 = h2.cam_from_gripper.translation() - Tt.translation();
  const Eigen::Vector3d sd2 = h2.tcp_covariance_m2.diagonal().cwiseSqrt();
  for (int k = 0; k < 3; ++k) EXPECT_LT(std::abs(err2(k)), 5 * sd2(k) + 1e-6) << "axis " << k;
  for (const auto& g : h2.gripper_points) {
    const auto& truth_pt = *std::find_if(paper().gripper_points.begin(), paper().gripper_points.end(),
                                         [&](const GripperPoint& p) { return p.name == g.name; });
    EXPECT_LT((g.in_gripper - truth_pt.in_gripper).norm(), 1e-4) << g.name;
  }
}

// calibrate-hand-eye tells the corner extractor the plate it has just found under the fingertips
// (detect::ContactPlate). On the Franka scenario's PCC views a dark disc often lies under a
// fingertip corner: without the plate the extractor finds fewer than 90 % of the corners there,
// calibrate-hand-eye 95 % or more. That holds from the true pose and from a nominal pose off by
// more than the first search radius: over a disc a corner shows no corner feature for the wider
// search to start from, and the extractor looks for it again from the pose that the corners found
// first give on the plate.
TEST(HandEye, TheExtractorIsToldThePlateUnderTheFingertips) {
  const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/franka_d435.yaml");
  const sim::SelfViewSimulator sim(s);
  const detect::PlatePattern pattern =
      detect::PlatePattern::parse("circles:" + std::to_string(s.plate.cols) + "x" + std::to_string(s.plate.rows) + ":" +
                                  std::to_string(s.plate.pitch_m) + ":" + std::to_string(s.plate.disc_diameter_m));
  GripperFile gripper = gripper_file_from_scenario(s);
  // The nominal pose off: the gripper 2 mm along x, 1.5 mm along y, and turned 1 degree about z.
  Eigen::Isometry3d off = Eigen::Isometry3d::Identity();
  off.linear() = Eigen::AngleAxisd(1.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  off.translation() << 0.002, 0.0015, 0.0;
  std::mt19937_64 rng(47);
  int visible = 0, plain = 0, from_truth = 0, from_off = 0;
  double nearest_offset_px = 1e9;
  for (int i = 0; i < 12; ++i) {
    const sim::Shot shot = sim.random_pcc_shot(rng, sim.draw_disturbance(size_t(i) % s.cases.size(), rng));
    const sim::Frame f = sim.render(shot);
    const auto obs = detect::extract_corners(f.image, s.camera, detect::corner_models(s, shot.cam_from_gripper),
                                             shot.cam_from_gripper);
    HandEyeOptions ho;
    ho.corners.gamma = s.imaging.gamma;
    gripper.nominal_cam_from_gripper = shot.cam_from_gripper;
    const HandEyeResult r = calibrate_hand_eye(f.image, s.camera, pattern, gripper, ho);
    gripper.nominal_cam_from_gripper = shot.cam_from_gripper * off;
    const HandEyeResult r_off = calibrate_hand_eye(f.image, s.camera, pattern, gripper, ho);
    for (size_t k = 0; k < obs.size(); ++k) {
      const sim::CornerTruth& t = f.truth.corners[k];
      if (!t.visible) continue;
      ++visible;
      plain += obs[k].visible;
      for (const auto& c : r.corners) from_truth += c.name == t.name && c.visible;
      for (const auto& c : r_off.corners) from_off += c.name == t.name && c.visible;
      const auto at_truth = project(s.camera, shot.cam_from_gripper * s.gripper_points[k].in_gripper);
      const auto at_off = project(s.camera, shot.cam_from_gripper * off * s.gripper_points[k].in_gripper);
      ASSERT_TRUE(at_truth && at_off);
      nearest_offset_px = std::min(nearest_offset_px, (*at_truth - *at_off).norm());
    }
  }
  std::printf("franka_d435 PCC views: %d corners visible, the extractor alone %d, calibrate-hand-eye %d from the "
              "true pose, %d from one at least %.1f px off\n",
              visible, plain, from_truth, from_off, nearest_offset_px);
  EXPECT_GT(nearest_offset_px, detect::CornerOptions{}.search_radius_px);
  EXPECT_LT(plain, 0.9 * visible);
  EXPECT_GE(from_truth, 0.95 * visible);
  EXPECT_LE(from_truth, visible);
  EXPECT_GE(from_off, 0.95 * visible);
  EXPECT_LE(from_off, visible);
}

TEST(CalibCli, BadInputsGiveClearErrorsAndWriteNothing) {
  const fs::path dir = selfview::test::fresh_test_dir("calib_bad");
  const std::string scen = test::paper_scenario_path();
  ASSERT_EQ(run("render " + scen + " --kind plate --count 1 --seed 5 --out " + (dir / "plate").string()), 0);
  ASSERT_EQ(run("render " + scen + " --kind pcc --count 1 --seed 6 --out " + (dir / "pcc").string()), 0);
  ASSERT_EQ(run("export-config " + scen + " --out " + (dir / "cfg").string()), 0);
  const std::string plate = (dir / "plate" / "plate_0000.png").string(), pcc = (dir / "pcc" / "pcc_0000.png").string();
  const std::string cam = (dir / "cfg" / "camera.yaml").string(), grip = (dir / "cfg" / "gripper.yaml").string();
  const std::string out = (dir / "out.yaml").string(), err = (dir / "err.txt").string();
  struct Case {
    std::string label, args, expect;
  };
  // A camera file with a NaN, a gripper file with one point.
  const std::string nan_cam = (dir / "nan_camera.yaml").string();
  {
    std::string t = read(cam);
    t.replace(t.find("fx: "), 4, "fx: .nan #");
    std::ofstream(nan_cam) << t;
  }
  const std::string one_point = (dir / "one_point.yaml").string();
  {
    GripperFile g = gripper_file_from_scenario(paper());
    g.points.resize(1);
    g.points[0].inner = false;
    save_gripper_file(one_point, g);
  }
  const std::string he = " --plate circles:8x8:0.01:0.005 --out " + out;
  const std::vector<Case> cases = {
      {"missing image", "calibrate-camera --pattern circles:8x8:0.01:0.005 --out " + out + " " + (dir / "nope.png").string(),
       "nope.png"},
      {"wrong pattern size", "calibrate-camera --pattern chessboard:9x6:0.025 --out " + out + " " + plate, "was not found"},
      {"missing camera file", "calibrate-hand-eye --camera " + (dir / "nope.yaml").string() + " --gripper " + grip + he + " " + pcc,
       "nope.yaml"},
      {"NaN in YAML", "calibrate-hand-eye --camera " + nan_cam + " --gripper " + grip + he + " " + pcc, "'fx'"},
      {"no gripper in the image", "calibrate-hand-eye --camera " + cam + " --gripper " + grip + he + " " + plate,
       "fingertip corner"},
      {"fewer than two corners", "calibrate-hand-eye --camera " + cam + " --gripper " + one_point + he + " " + pcc,
       "at least 2"},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(run(c.args, err), 2 << 8) << c.label;
    const std::string e = read(err);
    EXPECT_NE(e.find("selfview: error:"), std::string::npos) << c.label << ": " << e;
    EXPECT_NE(e.find(c.expect), std::string::npos) << c.label << ": " << e;
    EXPECT_FALSE(fs::exists(out)) << c.label;
  }
}
