#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <regex>

#include <unistd.h>

#include "selfview/scenario.h"
#include "synthetic.h"
#include "test_files.h"

using namespace selfview;

namespace {
const std::string kPaper = std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/paper.yaml";

std::string read(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// Writes the paper scenario with one regex substitution to a temp file.
std::string variant(const std::string& pattern, const std::string& replacement) {
  const std::string text = read(kPaper);
  const std::string changed = std::regex_replace(text, std::regex(pattern), replacement,
                                                 std::regex_constants::format_first_only);
  EXPECT_NE(changed, text) << "pattern did not match: " << pattern;
  // One file per test and process: ctest runs this file's tests in parallel.
  const std::string path = selfview::test::test_tmp_path("scenario_variant", "scenario.yaml");
  std::ofstream(path) << changed;
  return path;
}

std::string error_of(const std::string& path) {
  try {
    load_scenario(path);
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Scenario, PaperFileIsThePapersSetUp) {
  const Scenario s = load_scenario(kPaper);
  EXPECT_EQ(s.name, "paper");
  EXPECT_EQ(s.camera.width, 768);
  EXPECT_EQ(s.camera.height, 576);
  EXPECT_DOUBLE_EQ(s.camera.fx, 962.0);
  EXPECT_NEAR(s.camera.kappa_px2(), 1.9e-7, 1e-20);
  EXPECT_NEAR(s.mount.tilt_rad * 180.0 / M_PI, 32.0, 1e-5);
  EXPECT_EQ(s.inner_indices().size(), 4u);
  ASSERT_EQ(s.cases.size(), 2u);
  EXPECT_EQ(s.cases[0].trials, 20);
  EXPECT_EQ(s.cases[1].trials, 20);
  EXPECT_EQ(s.cases[0].paper.at("4P-U").mean_mm.z(), 0.04);
  // Fingertip corners about 0.1 m from the camera.
  const Eigen::Isometry3d cg = s.mount.cam_from_gripper();
  for (const auto& g : s.gripper_points) {
    const double dist = (cg * g.in_gripper).norm();
    EXPECT_GT(dist, 0.09);
    EXPECT_LT(dist, 0.115);
  }
  // The mount matches the test geometry: tilted 32 deg, TCP 0.1 m ahead on the optical axis.
  EXPECT_LT((cg.matrix() - test::paper_cam_from_gripper().matrix()).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(Scenario, DisturbanceSizesMatchTheCases) {
  const Scenario s = load_scenario(kPaper);
  const Eigen::Vector3d tcp = s.mount.cam_from_gripper().translation();
  for (const auto& c : s.cases) {
    const double a = angle_for_displacement(c.axis_in_cam, c.pivot_in_cam, tcp, *c.tcp_displacement_m);
    const Eigen::Vector3d moved = disturbance_cam_new_from_cam(c.axis_in_cam, c.pivot_in_cam, a) * tcp;
    EXPECT_NEAR((moved - tcp).norm(), *c.tcp_displacement_m, 1e-12) << c.name;
  }
  // Table 1 moves the TCP mostly along camera +x, Table 2 mostly along camera y.
  const auto disp = [&](const DisturbanceCase& c) {
    const double a = angle_for_displacement(c.axis_in_cam, c.pivot_in_cam, tcp, *c.tcp_displacement_m);
    return Eigen::Vector3d(disturbance_cam_new_from_cam(c.axis_in_cam, c.pivot_in_cam, a) * tcp - tcp);
  };
  const Eigen::Vector3d d1 = disp(s.cases[0]), d2 = disp(s.cases[1]);
  EXPECT_GT(d1.x(), 0.9 * d1.norm());
  EXPECT_GT(std::abs(d2.y()), 0.9 * d2.norm());
  // The paper's rule of thumb: about 0.5 deg per mm at the TCP.
  const double a1 = angle_for_displacement(s.cases[0].axis_in_cam, s.cases[0].pivot_in_cam, tcp, 0.001);
  EXPECT_NEAR(a1 * 180.0 / M_PI, 0.5, 0.1);
  EXPECT_THROW(angle_for_displacement(Eigen::Vector3d::UnitY(), Eigen::Vector3d::Zero(), tcp, 1.0),
               std::invalid_argument);
}

TEST(Scenario, NoiseModelConstantsAreOptional) {
  const Scenario paper = load_scenario(kPaper);
  EXPECT_FALSE(paper.pcc_corner_cov_scale);
  EXPECT_FALSE(paper.disc_focal_excess_variance);
  const Scenario s = load_scenario(variant(
      "corner_sigma_px: 0.05", "corner_sigma_px: 0.05\n  pcc_corner_cov_scale: 1.5\n  disc_focal_excess_variance: 0.2"));
  ASSERT_TRUE(s.pcc_corner_cov_scale);
  ASSERT_TRUE(s.disc_focal_excess_variance);
  EXPECT_DOUBLE_EQ(*s.pcc_corner_cov_scale, 1.5);
  EXPECT_DOUBLE_EQ(*s.disc_focal_excess_variance, 0.2);
  const std::string e =
      error_of(variant("corner_sigma_px: 0.05", "corner_sigma_px: 0.05\n  pcc_corner_cov_scale: 0"));
  EXPECT_NE(e.find("noise.pcc_corner_cov_scale"), std::string::npos) << e;
}

TEST(Scenario, ErrorsNameTheFileAndTheKey) {
  EXPECT_NE(error_of("/nonexistent/x.yaml").find("/nonexistent/x.yaml"), std::string::npos);

  std::string path = variant("f_px: 962.0", "f_px: -5");
  std::string e = error_of(path);
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("camera.f_px"), std::string::npos) << e;

  e = error_of(variant("pitch_m: 0.010", "pitch_m: .nan"));
  EXPECT_NE(e.find("plate.pitch_m"), std::string::npos) << e;
  EXPECT_NE(e.find("finite"), std::string::npos) << e;

  e = error_of(variant("distance_m: 0.100", "distance_m: far"));
  EXPECT_NE(e.find("mount.distance_m"), std::string::npos) << e;
  EXPECT_NE(e.find("'far'"), std::string::npos) << e;

  e = error_of(variant("\n  width: 768", "\n  breadth: 768"));
  EXPECT_NE(e.find("camera.width' is missing"), std::string::npos) << e;

  e = error_of(variant("trials: 20", "trials: 2.5"));
  EXPECT_NE(e.find("cases[0].trials"), std::string::npos) << e;

  e = error_of(variant(R"(axis_in_cam: \[0.0, -1.0, 0.0\])", "axis_in_cam: [0, 0]"));
  EXPECT_NE(e.find("cases[0].axis_in_cam"), std::string::npos) << e;

  e = error_of(variant(R"(\{name: inner_left_back,   xyz_m: \[-0.025,  0.008, 0.0\], inner: true\})",
                       "{name: inner_left_back, xyz_m: [-0.025, 0.008, 0.0]}"));
  EXPECT_NE(e.find("exactly four"), std::string::npos) << e;

  e = error_of(variant("distance_m: 0.100", "distance_m: 0.02"));
  EXPECT_NE(e.find("not in the image"), std::string::npos) << e;

  e = error_of(variant("version: 1", "version: 7"));
  EXPECT_NE(e.find("version"), std::string::npos) << e;

  e = error_of(variant("name: paper", "name: [paper"));
  EXPECT_NE(e.find("not valid YAML"), std::string::npos) << e;
}

TEST(Scenario, HarshImagingKeysAreReadAndCheckedNamingTheKey) {
  const std::string ok = variant("  bits: 8\n",
                                 "  bits: 8\n  illumination_ratio: 3.0\n  shadow_depth: 0.6\n  gamma: 2.2\n"
                                 "  auto_exposure_grey: 110\n  jpeg_quality: 75\n");
  const Scenario s = load_scenario(ok);
  EXPECT_DOUBLE_EQ(s.imaging.illumination_ratio, 3.0);
  EXPECT_DOUBLE_EQ(s.imaging.shadow_depth, 0.6);
  EXPECT_DOUBLE_EQ(s.imaging.gamma, 2.2);
  EXPECT_DOUBLE_EQ(s.imaging.auto_exposure_grey, 110.0);
  EXPECT_EQ(s.imaging.jpeg_quality, 75);
  const std::string print = variant("  object_albedo: 0.25\n",
                                    "  object_albedo: 0.25\n  ink_bleed: -0.03\n  plate_marks: both\n"
                                    "  plate_bend_m: 0.001\n  table_texture: 0.0\n");
  const Scenario p = load_scenario(print);
  EXPECT_DOUBLE_EQ(p.scene.table_texture, 0.0);
  EXPECT_DOUBLE_EQ(p.scene.ink_bleed, -0.03);
  EXPECT_EQ(p.scene.plate_marks, "both");
  EXPECT_DOUBLE_EQ(p.scene.plate_bend_m, 0.001);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"  bits: 8\n  illumination_ratio: 0.5\n", "'imaging.illumination_ratio'"},
      {"  bits: 8\n  shadow_depth: 1.0\n", "'imaging.shadow_depth'"},
      {"  bits: 8\n  gamma: 0\n", "'imaging.gamma'"},
      {"  bits: 8\n  jpeg_quality: 101\n", "'imaging.jpeg_quality'"},
      {"  bits: 8\n  auto_exposure_grey: 300\n", "'imaging.auto_exposure_grey'"},
  };
  for (const auto& [text, key] : bad) {
    const std::string path = variant("  bits: 8\n", text), e = error_of(path);
    EXPECT_NE(e.find(key), std::string::npos) << text << " -> " << e;
    EXPECT_EQ(e.rfind(path, 0), 0u) << e;  // the file first
  }
  for (const auto& [text, key] : std::vector<std::pair<std::string, std::string>>{
           {"  object_albedo: 0.25\n  ink_bleed: 0.2\n", "'scene.ink_bleed'"},
           {"  object_albedo: 0.25\n  plate_marks: words\n", "'scene.plate_marks'"},
           {"  object_albedo: 0.25\n  plate_bend_m: 0.01\n", "'scene.plate_bend_m'"},
           {"  object_albedo: 0.25\n  table_texture: -1\n", "'scene.table_texture'"},
           {"  object_albedo: 0.25\n  finger_specular: 1.5\n", "'scene.finger_specular'"},
           {"  object_albedo: 0.25\n  finger_shininess: 0.5\n", "'scene.finger_shininess'"}}) {
    const std::string e = error_of(variant("  object_albedo: 0.25\n", text));
    EXPECT_NE(e.find(key), std::string::npos) << text << " -> " << e;
  }
}

// The fingers as machined parts: rounded edges (fingers) and a highlight (scene), read and checked.
TEST(Scenario, FingerEdgeRadiusAndHighlightAreReadAndChecked) {
  const Scenario s = load_scenario(variant("  length_m: 0.120\n", "  length_m: 0.120\n  edge_radius_m: 0.0004\n"));
  EXPECT_DOUBLE_EQ(s.fingers.edge_radius_m, 0.0004);
  const Scenario h = load_scenario(
      variant("  object_albedo: 0.25\n", "  object_albedo: 0.25\n  finger_specular: 0.3\n  finger_shininess: 25\n"));
  EXPECT_DOUBLE_EQ(h.scene.finger_specular, 0.3);
  EXPECT_DOUBLE_EQ(h.scene.finger_shininess, 25.0);
  for (const char* r : {"0.003", "-0.0001"}) {
    const std::string e =
        error_of(variant("  length_m: 0.120\n", std::string("  length_m: 0.120\n  edge_radius_m: ") + r + "\n"));
    EXPECT_NE(e.find("'fingers.edge_radius_m'"), std::string::npos) << r << " -> " << e;
  }
}
