// camera.yaml, gripper.yaml, hand_eye.yaml: round trips, clear errors naming
// file and key, nothing written on a bad save, and the scenario export.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>

#include <unistd.h>

#include "paper_scenario.h"
#include "selfview/calib/files.h"
#include "selfview/calib/hand_eye.h"
#include "selfview/lie.h"
#include "test_files.h"

using namespace selfview;
namespace fs = std::filesystem;

namespace {

std::string read(const std::string& path) { return selfview::test::read_file(path); }

std::string tmp(const std::string& name) { return selfview::test::test_tmp_path("calib_files", name); }

/// Replaces the first match of `pattern` in `text` and writes it to `path`.
std::string variant(const std::string& text, const std::string& pattern, const std::string& repl,
                    const std::string& path) {
  const std::string changed =
      std::regex_replace(text, std::regex(pattern), repl, std::regex_constants::format_first_only);
  EXPECT_NE(changed, text) << "pattern did not match: " << pattern;
  std::ofstream(path) << changed;
  return path;
}

template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}

CameraFile sample_camera() {
  CameraFile c;
  c.camera = CameraModel::paper(768, 576, 962.5, 1.9e-7);
  c.camera.cx = 380.25;
  c.rms_px = 0.071;
  c.views = 2;
  c.std = {{"fx", 0.4}, {"kdu", 0.002}};
  c.per_view_rms_px = {0.07, 0.072};
  c.fixed = {"aspect"};
  c.pattern = "circles:8x8:0.01:0.005";
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = so3_exp(Eigen::Vector3d(0.1, -0.2, 0.3));
  T.translation() << 0.01, -0.02, 0.12;
  c.per_view = {{"a.png", 60, 0.07, T}, {"b \"q\".png", 58, 0.072, T.inverse()}};
  return c;
}

}  // namespace

TEST(CalibFiles, CameraRoundTripIsExact) {
  const CameraFile c = sample_camera();
  const std::string p = tmp("camera.yaml");
  save_camera_file(p, c);
  const CameraFile r = load_camera_file(p);
  EXPECT_EQ(r.camera.width, 768);
  EXPECT_EQ(r.camera.fx, c.camera.fx);
  EXPECT_EQ(r.camera.cx, c.camera.cx);
  EXPECT_EQ(r.camera.kdu, c.camera.kdu);
  EXPECT_EQ(r.rms_px, c.rms_px);
  EXPECT_EQ(r.views, 2);
  EXPECT_EQ(r.std, c.std);
  EXPECT_EQ(r.per_view_rms_px, c.per_view_rms_px);
  EXPECT_EQ(r.fixed, c.fixed);
  EXPECT_EQ(r.pattern, c.pattern);
  ASSERT_EQ(r.per_view.size(), 2u);
  EXPECT_EQ(r.per_view[1].image, "b \"q\".png");
  EXPECT_EQ(r.per_view[0].points, 60);
  EXPECT_LT((r.per_view[0].cam_from_plate.matrix() - c.per_view[0].cam_from_plate.matrix()).norm(), 1e-15);
  // The file says both kappa conventions.
  const std::string text = read(p);
  EXPECT_NE(text.find("kappa_px2:"), std::string::npos);
  EXPECT_NE(text.find("kdu:"), std::string::npos);
}

TEST(CalibFiles, UncalibratedCameraOmitsRms) {
  CameraFile c;
  c.camera = CameraModel::paper(640, 480, 500.0, 0.0);
  const std::string p = tmp("camera_plain.yaml");
  save_camera_file(p, c);
  const CameraFile r = load_camera_file(p);
  EXPECT_TRUE(std::isnan(r.rms_px));
  EXPECT_EQ(r.views, 0);
}

TEST(CalibFiles, CameraErrorsNameFileAndKey) {
  const std::string p = tmp("camera_ok.yaml");
  save_camera_file(p, sample_camera());
  const std::string text = read(p);
  struct Case {
    std::string pattern, repl, key;
  };
  const std::vector<Case> cases = {
      {"fx: [^ ]+", "fx: .nan", "'fx'"},
      {"fy: [^ ]+", "fy: .inf", "'fy'"},
      {"cx: [^ ]+", "cx: abc", "'cx'"},
      {"rms_px: [^ \\n]+\\n", "rms_px: -.inf\n", "'rms_px'"},
      {"version: 1", "version: 2", "'version'"},
      {"version: 1\\n", "", "'version' is missing"},
      {"width: 768\\n", "", "'width' is missing"},
      {"kappa_px2: [^ ]+", "kappa_px2: 1e-3", "'kappa_px2'"},
      {"  fx: 0.4", "  fx: .nan", "'std.fx'"},
      {"cam_from_plate: \\[[^\\]]*\\]", "cam_from_plate: [1, 2, 3]", "'per_view[0].cam_from_plate'"},
  };
  for (const Case& c : cases) {
    const std::string bad = variant(text, c.pattern, c.repl, tmp("camera_bad.yaml"));
    const std::string e = error_of([&] { load_camera_file(bad); });
    EXPECT_NE(e.find(bad), std::string::npos) << c.pattern << " -> " << e;
    EXPECT_NE(e.find(c.key), std::string::npos) << c.pattern << " -> " << e;
  }
  EXPECT_NE(error_of([] { load_camera_file(tmp("no_such_file.yaml")); }).find("no_such_file.yaml"),
            std::string::npos);
}

TEST(CalibFiles, BadSaveLeavesTheOldFile) {
  const std::string p = tmp("camera_keep.yaml");
  save_camera_file(p, sample_camera());
  const std::string before = read(p);
  CameraFile bad = sample_camera();
  bad.std["fx"] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(error_of([&] { save_camera_file(p, bad); }).find("std.fx"), std::string::npos);
  EXPECT_EQ(read(p), before);
  HandEyeFile h;
  h.covariance(2, 2) = std::numeric_limits<double>::infinity();
  const std::string hp = tmp("hand_eye_never.yaml");
  EXPECT_NE(error_of([&] { save_hand_eye_file(hp, h); }).find("covariance"), std::string::npos);
  EXPECT_FALSE(fs::exists(hp));
  for (const auto& e : fs::directory_iterator(fs::path(p).parent_path()))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
}

TEST(CalibFiles, GripperRoundTripAndInferredCorners) {
  const Scenario& s = test::paper_scenario();
  const GripperFile g = gripper_file_from_scenario(s);
  const std::string p = tmp("gripper.yaml");
  save_gripper_file(p, g);
  const GripperFile r = load_gripper_file(p);
  ASSERT_EQ(r.points.size(), s.gripper_points.size());
  for (size_t i = 0; i < r.points.size(); ++i) {
    EXPECT_EQ(r.points[i].name, s.gripper_points[i].name);
    EXPECT_EQ(r.points[i].in_gripper, s.gripper_points[i].in_gripper);
    EXPECT_EQ(r.points[i].inner, s.gripper_points[i].inner);
  }
  EXPECT_EQ(r.fingers.opening_m, s.fingers.opening_m);
  ASSERT_TRUE(r.nominal_cam_from_gripper);
  EXPECT_LT((r.nominal_cam_from_gripper->matrix() - s.mount.cam_from_gripper().matrix()).norm(), 1e-15);

  // Names only: the nominal coordinates are the scenario's points.
  GripperFile names;
  names.fingers = s.fingers;
  for (const auto& gp : s.gripper_points) names.corners.push_back(gp.name);
  const std::string pn = tmp("gripper_names.yaml");
  save_gripper_file(pn, names);
  const auto nominal = nominal_gripper_points(load_gripper_file(pn));
  ASSERT_EQ(nominal.size(), s.gripper_points.size());
  for (size_t i = 0; i < nominal.size(); ++i) {
    EXPECT_EQ(nominal[i].name, s.gripper_points[i].name);
    EXPECT_LT((nominal[i].in_gripper - s.gripper_points[i].in_gripper).norm(), 1e-15);
    EXPECT_EQ(nominal[i].inner, s.gripper_points[i].inner);
  }
  EXPECT_THROW(fingertip_corner("middle_left_front", s.fingers), std::invalid_argument);

  const std::string text = read(pn);
  const std::string e1 =
      error_of([&] { load_gripper_file(variant(text, "inner_left_back, ", "", tmp("g_bad.yaml"))); });
  EXPECT_NE(e1.find("'corners'"), std::string::npos) << e1;
  const std::string e2 =
      error_of([&] { load_gripper_file(variant(text, "opening_m: [^\\n]+", "opening_m: .nan", tmp("g_bad.yaml"))); });
  EXPECT_NE(e2.find("'fingers.opening_m'"), std::string::npos) << e2;
  const std::string e3 =
      error_of([&] { load_gripper_file(variant(text, "inner_left_back", "inner_left_side", tmp("g_bad.yaml"))); });
  EXPECT_NE(e3.find("corners[3]"), std::string::npos) << e3;

  // Rounded fingers: the radius is kept, sharp ones write none, and a radius the fingers cannot have
  // is refused naming the key, on load and on save (which then leaves the old file).
  EXPECT_EQ(text.find("edge_radius_m"), std::string::npos);
  GripperFile rounded = names;
  rounded.fingers.edge_radius_m = 0.0003;
  save_gripper_file(pn, rounded);
  EXPECT_EQ(load_gripper_file(pn).fingers.edge_radius_m, 0.0003);
  const std::string rounded_text = read(pn);
  for (const char* bad : {"-0.0001", "0.006", ".nan"}) {
    const std::string e = error_of([&] {
      load_gripper_file(variant(rounded_text, "edge_radius_m: [^\\n]+", std::string("edge_radius_m: ") + bad,
                                tmp("g_bad.yaml")));
    });
    EXPECT_NE(e.find("'fingers.edge_radius_m'"), std::string::npos) << bad << " -> " << e;
  }
  rounded.fingers.edge_radius_m = 0.009;  // over half the 10 mm thickness
  EXPECT_THROW(save_gripper_file(pn, rounded), FileError);
  EXPECT_EQ(read(pn), rounded_text);
}

TEST(CalibFiles, HandEyeRoundTrip) {
  HandEyeFile h;
  h.cam_from_gripper.linear() = so3_exp(Eigen::Vector3d(0.5, 0.01, -0.02));
  h.cam_from_gripper.translation() << 0.001, 0.002, 0.1;
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Random();
  h.covariance = 1e-8 * A * A.transpose();
  h.tcp_covariance_m2 = h.covariance.bottomRightCorner<3, 3>();
  h.gripper_points = test::paper_scenario().gripper_points;
  h.rms_px = 0.08;
  h.image = "pcc.png";
  h.method = "joint";
  h.camera = test::paper_scenario().camera;
  h.cam_from_plate = h.cam_from_gripper;
  const std::string p = tmp("hand_eye.yaml");
  save_hand_eye_file(p, h);
  const HandEyeFile r = load_hand_eye_file(p);
  EXPECT_LT((r.cam_from_gripper.matrix() - h.cam_from_gripper.matrix()).norm(), 1e-15);
  EXPECT_LT((r.covariance - h.covariance).cwiseAbs().maxCoeff(), 1e-15 * h.covariance.cwiseAbs().maxCoeff());
  EXPECT_LT((r.tcp_covariance_m2 - h.tcp_covariance_m2).cwiseAbs().maxCoeff(), 1e-15 * h.covariance.cwiseAbs().maxCoeff());
  EXPECT_EQ(r.gripper_points.size(), h.gripper_points.size());
  EXPECT_EQ(r.rms_px, 0.08);
  EXPECT_EQ(r.image, "pcc.png");
  EXPECT_EQ(r.method, "joint");
  ASSERT_TRUE(r.camera && r.cam_from_plate);
  EXPECT_EQ(r.camera->kdu, h.camera->kdu);

  const std::string text = read(p);
  const std::string e = error_of(
      [&] { load_hand_eye_file(variant(text, "cam_from_gripper: \\[[^,]+", "cam_from_gripper: [2", tmp("h_bad.yaml"))); });
  EXPECT_NE(e.find("'cam_from_gripper'"), std::string::npos) << e;
  EXPECT_NE(e.find("rigid"), std::string::npos) << e;
  const std::string e2 =
      error_of([&] { load_hand_eye_file(variant(text, "rms_px: [^\\n]+", "rms_px: .nan", tmp("h_bad.yaml"))); });
  EXPECT_NE(e2.find("'rms_px'"), std::string::npos) << e2;
}

TEST(CalibFiles, ExportConfigCommandWritesTheScenarioTruth) {
  const fs::path dir = selfview::test::fresh_test_dir("export_config");
  const std::string cmd = std::string(SELFVIEW_CLI) + " export-config " + test::paper_scenario_path() + " --out " +
                          dir.string() + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const Scenario& s = test::paper_scenario();
  const CameraFile c = load_camera_file((dir / "camera.yaml").string());
  EXPECT_EQ(c.camera.fx, s.camera.fx);
  EXPECT_EQ(c.camera.kdu, s.camera.kdu);
  const GripperFile g = load_gripper_file((dir / "gripper.yaml").string());
  EXPECT_EQ(g.points.size(), s.gripper_points.size());
  const HandEyeFile h = load_hand_eye_file((dir / "hand_eye.yaml").string());
  EXPECT_LT((h.cam_from_gripper.matrix() - s.mount.cam_from_gripper().matrix()).norm(), 1e-15);
  EXPECT_EQ(h.method, "scenario");
}

TEST(HandEyeOptions, ScenarioNoiseModelOverridesTheDefaults) {
  Scenario s = test::paper_scenario();
  calib::HandEyeOptions o = calib::hand_eye_options(s);
  EXPECT_EQ(o.corner_cov_scale, calib::kPccCornerCovScale);
  EXPECT_EQ(o.focal_excess_variance, calib::kDiscFocalExcessVariance);
  // The off-line image's corners: every edge pixel fitted, which kPccCornerCovScale was measured with.
  EXPECT_TRUE(o.corners.pixel_line_fit);
  EXPECT_FALSE(detect::CornerOptions{}.pixel_line_fit);
  s.pcc_corner_cov_scale = 2.0;
  s.disc_focal_excess_variance = 0.1;
  o = calib::hand_eye_options(s);
  EXPECT_EQ(o.corner_cov_scale, 2.0);
  EXPECT_EQ(o.focal_excess_variance, 0.1);
}
