#include "selfview/scenario.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "selfview/lie.h"
#include "yaml_node.h"

namespace selfview {

Eigen::Isometry3d Mount::gripper_from_cam() const {
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(-tilt_rad, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(pan_rad, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()))
                                .toRotationMatrix();
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.linear() = R;
  g.translation() = aim_in_gripper - distance_m * R.col(2);
  return g;
}

std::vector<int> Scenario::inner_indices() const {
  std::vector<int> out;
  for (size_t i = 0; i < gripper_points.size(); ++i)
    if (gripper_points[i].inner) out.push_back(int(i));
  return out;
}

std::vector<int> Scenario::outer_indices() const {
  std::vector<int> out;
  for (size_t i = 0; i < gripper_points.size(); ++i)
    if (!gripper_points[i].inner) out.push_back(int(i));
  return out;
}

std::string edge_radius_problem(const Fingers& f, double r) {
  const double half = 0.5 * std::min(f.thickness_m, f.depth_m);
  if (r >= 0.0 && r <= 0.002 && r < half) return {};
  return "must be in [0, 0.002] m and under half the thickness and depth (" + std::to_string(half) + " m), got " +
         std::to_string(r);
}

Eigen::Isometry3d disturbance_cam_new_from_cam(const Eigen::Vector3d& axis_in_cam,
                                               const Eigen::Vector3d& pivot_in_cam, double angle_rad) {
  Eigen::Isometry3d body = Eigen::Isometry3d::Identity();
  body.linear() = so3_exp(axis_in_cam.normalized() * angle_rad);
  body.translation() = pivot_in_cam - body.linear() * pivot_in_cam;
  return body.inverse();
}

double angle_for_displacement(const Eigen::Vector3d& axis_in_cam, const Eigen::Vector3d& pivot_in_cam,
                              const Eigen::Vector3d& point_in_cam, double tcp_displacement_m) {
  const Eigen::Vector3d a = axis_in_cam.normalized();
  const Eigen::Vector3d v = point_in_cam - pivot_in_cam;
  const double r = (v - a * a.dot(v)).norm();
  const double chord = std::abs(tcp_displacement_m);
  if (!(chord <= 2.0 * r))
    throw std::invalid_argument("disturbance: a TCP displacement of " + std::to_string(chord) +
                                " m is more than a turn about this axis can give (2 r = " +
                                std::to_string(2.0 * r) + " m)");
  return std::copysign(2.0 * std::asin(chord / (2.0 * r)), tcp_displacement_m);
}

DisturbanceDraw draw_disturbance(const DisturbanceCase& c, const Eigen::Vector3d& tcp_in_cam,
                                 std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  DisturbanceDraw d;
  d.axis_in_cam = c.axis_in_cam;
  if (c.axis_jitter_rad > 0.0) {
    const Eigen::Vector3d r(n01(rng), n01(rng), n01(rng));
    Eigen::Vector3d perp = r - c.axis_in_cam * c.axis_in_cam.dot(r);
    if (perp.norm() < 1e-12) perp = c.axis_in_cam.unitOrthogonal();
    d.axis_in_cam = so3_exp(perp.normalized() * (c.axis_jitter_rad * n01(rng))) * c.axis_in_cam;
  }
  if (c.angle_rad) {
    d.angle_rad = *c.angle_rad + c.spread * n01(rng);
  } else {
    const double disp = *c.tcp_displacement_m + c.spread * n01(rng);
    d.angle_rad = angle_for_displacement(d.axis_in_cam, c.pivot_in_cam, tcp_in_cam, disp);
  }
  return d;
}

namespace {

/// Scenario errors name the file and the key (the top level as ''); a
/// key given as null counts as present.
struct ScenarioKeys {
  using Error = ScenarioError;
  static constexpr const char* kTopLevel = "";
  static constexpr bool kNullIsMissing = false;
};
using Node = yaml::Node<ScenarioKeys>;

CameraModel read_camera(const Node& c) {
  CameraModel cam;
  cam.width = c["width"].integer(1);
  cam.height = c["height"].integer(1);
  if (c.has("f_px")) {
    if (c.has("fx_px") || c.has("fy_px")) c.fail("give either f_px or fx_px and fy_px, not both");
    cam.fx = cam.fy = c["f_px"].positive();
  } else {
    cam.fx = c["fx_px"].positive();
    cam.fy = c["fy_px"].positive();
  }
  cam.cx = 0.5 * (cam.width - 1);
  cam.cy = 0.5 * (cam.height - 1);
  if (c.has("principal_point_px")) {
    const Node pp = c["principal_point_px"];
    if (pp.size() != 2) pp.fail("expected [cx, cy]");
    cam.cx = pp.at(0).number();
    cam.cy = pp.at(1).number();
  }
  if (c.has("kappa_px2") == c.has("kdu")) c.fail("give exactly one of kappa_px2 and kdu");
  cam.kdu = c.has("kdu") ? c["kdu"].number() : c["kappa_px2"].number() * cam.fx * cam.fx;
  cam.validate();
  return cam;
}

DisturbanceCase read_case(const Node& n) {
  DisturbanceCase d;
  d.name = n["name"].str();
  if (n.has("description")) d.description = n["description"].str();
  d.axis_in_cam = n["axis_in_cam"].vec3();
  if (!(d.axis_in_cam.norm() > 1e-12)) n["axis_in_cam"].fail("must not be zero");
  d.axis_in_cam.normalize();
  d.pivot_in_cam = n["pivot_in_cam_m"].vec3();
  if (n.has("angle_rad") == n.has("tcp_displacement_m"))
    n.fail("give exactly one of angle_rad and tcp_displacement_m");
  if (n.has("angle_rad")) d.angle_rad = n["angle_rad"].number();
  if (n.has("tcp_displacement_m")) d.tcp_displacement_m = n["tcp_displacement_m"].number();
  if (n.has("spread")) d.spread = n["spread"].non_negative();
  if (n.has("axis_jitter_rad")) d.axis_jitter_rad = n["axis_jitter_rad"].non_negative();
  d.trials = n.has("trials") ? n["trials"].integer(1) : 20;
  if (n.has("paper")) {
    const Node p = n["paper"];
    if (!p.has("methods")) p.fail("expected a 'methods' mapping");
    const Node m = p["methods"];
    for (const auto& method : m.keys()) {
      PaperFigures f;
      f.mean_mm = m[method]["mean_mm"].vec3();
      f.max_mm = m[method]["max_mm"].vec3();
      d.paper[method] = f;
    }
  }
  return d;
}

}  // namespace

Scenario load_scenario(const std::string& path) {
  YAML::Node root;
  {
    std::ifstream in(path);
    if (!in) throw ScenarioError(path + ": cannot open the scenario file");
    try {
      root = YAML::Load(in);
    } catch (const YAML::Exception& e) {
      throw ScenarioError(path + ": not valid YAML: " + e.what());
    }
  }
  if (!root.IsMap()) throw ScenarioError(path + ": expected a mapping at the top level");
  const Node top(root, path, "");
  Scenario s;
  s.file = path;
  const int version = top["version"].integer(1);
  if (version != 1) top["version"].fail("this selfview reads version 1, got " + std::to_string(version));
  s.name = top["name"].str();
  s.seed = std::uint64_t(top["seed"].integer(0));
  s.camera = [&] {
    try {
      return read_camera(top["camera"]);
    } catch (const std::invalid_argument& e) {
      throw ScenarioError(path + ": key 'camera': " + e.what());
    }
  }();

  const Node pts = top["gripper"]["points"];
  for (size_t i = 0; i < pts.size(); ++i) {
    GripperPoint g;
    g.name = pts.at(i)["name"].str();
    g.in_gripper = pts.at(i)["xyz_m"].vec3();
    g.inner = pts.at(i).has("inner") && pts.at(i)["inner"].boolean();
    for (const auto& other : s.gripper_points)
      if (other.name == g.name) pts.at(i)["name"].fail("duplicate point name '" + g.name + "'");
    s.gripper_points.push_back(g);
  }
  if (s.gripper_points.size() < 3) pts.fail("needs at least 3 gripper points");
  // Inner corners first, file order kept otherwise: "4P" means the rectangle.
  std::stable_partition(s.gripper_points.begin(), s.gripper_points.end(),
                        [](const GripperPoint& g) { return g.inner; });
  if (!s.inner_indices().empty() && s.inner_indices().size() != 4)
    pts.fail("exactly four points (the fingertip rectangle) may be marked inner, got " +
             std::to_string(s.inner_indices().size()));

  const Node m = top["mount"];
  s.mount.tilt_rad = m["tilt_rad"].number();
  s.mount.pan_rad = m.number_or("pan_rad", 0.0);
  s.mount.roll_rad = m.number_or("roll_rad", 0.0);
  s.mount.distance_m = m["distance_m"].positive();
  if (m.has("aim_in_gripper_m")) s.mount.aim_in_gripper = m["aim_in_gripper_m"].vec3();

  const Node p = top["plate"];
  s.plate.rows = p["rows"].integer(2);
  s.plate.cols = p["cols"].integer(2);
  s.plate.pitch_m = p["pitch_m"].positive();
  s.plate.disc_diameter_m = p["disc_diameter_m"].positive();
  if (s.plate.disc_diameter_m >= s.plate.pitch_m)
    p["disc_diameter_m"].fail("discs must be smaller than the pitch");

  if (top.has("fingers")) {
    const Node f = top["fingers"];
    s.fingers.opening_m = f["opening_m"].positive();
    s.fingers.thickness_m = f["thickness_m"].positive();
    s.fingers.depth_m = f["depth_m"].positive();
    s.fingers.length_m = f["length_m"].positive();
    if (f.has("edge_radius_m")) {
      const double r = f["edge_radius_m"].non_negative();
      const std::string problem = edge_radius_problem(s.fingers, r);
      if (!problem.empty()) f["edge_radius_m"].fail(problem);
      s.fingers.edge_radius_m = r;
    }
  }
  if (top.has("scene")) {
    const Node c = top["scene"];
    SceneSettings& d = s.scene;
    auto albedo = [&](const char* key, double* v) {
      if (!c.has(key)) return;
      *v = c[key].number();
      if (*v < 0.0 || *v > 1.0) c[key].fail("an albedo is in [0, 1]");
    };
    albedo("plate_albedo", &d.plate_albedo);
    albedo("disc_albedo", &d.disc_albedo);
    albedo("finger_albedo", &d.finger_albedo);
    if (c.has("finger_specular")) {
      d.finger_specular = c["finger_specular"].number();
      if (!(d.finger_specular >= 0.0 && d.finger_specular <= 1.0))
        c["finger_specular"].fail("must be in [0, 1] (a radiance), got " + std::to_string(d.finger_specular));
    }
    if (c.has("finger_shininess")) {
      d.finger_shininess = c["finger_shininess"].number();
      if (!(d.finger_shininess >= 1.0 && d.finger_shininess <= 10000.0))
        c["finger_shininess"].fail("must be in [1, 10000], got " + std::to_string(d.finger_shininess));
    }
    albedo("table_albedo", &d.table_albedo);
    if (c.has("table_texture")) {
      d.table_texture = c["table_texture"].number();
      if (!(d.table_texture >= 0.0 && d.table_texture <= 3.0))
        c["table_texture"].fail("must be in [0, 3] (times the default contrast), got " + std::to_string(d.table_texture));
    }
    albedo("object_albedo", &d.object_albedo);
    albedo("ambient", &d.ambient);
    if (c.has("plate_margin_m")) d.plate_margin_m = c["plate_margin_m"].non_negative();
    if (c.has("plate_table_gap_m")) d.plate_table_gap_m = c["plate_table_gap_m"].positive();
    if (c.has("table_distance_m")) d.table_distance_m = c["table_distance_m"].positive();
    if (c.has("to_light_in_cam")) {
      d.to_light_in_cam = c["to_light_in_cam"].vec3();
      if (!(d.to_light_in_cam.norm() > 0.0)) c["to_light_in_cam"].fail("must not be zero");
    }
    if (c.has("object")) d.object = c["object"].boolean();
    if (c.has("object_size_m")) d.object_size_m = c["object_size_m"].vec3();
    if (c.has("object_centre_in_gripper_m")) d.object_centre_in_gripper_m = c["object_centre_in_gripper_m"].vec3();
    if (c.has("ink_bleed")) {
      d.ink_bleed = c["ink_bleed"].number();
      if (std::abs(d.ink_bleed) > 0.1) c["ink_bleed"].fail("must be in [-0.1, 0.1], got " + std::to_string(d.ink_bleed));
    }
    if (c.has("plate_marks")) {
      d.plate_marks = c["plate_marks"].str();
      if (d.plate_marks != "none" && d.plate_marks != "digits" && d.plate_marks != "lines" && d.plate_marks != "both")
        c["plate_marks"].fail("expected none, digits, lines or both, got '" + d.plate_marks + "'");
    }
    if (c.has("plate_mark_clearance_m")) d.plate_mark_clearance_m = c["plate_mark_clearance_m"].non_negative();
    if (c.has("plate_mark_stroke_m")) d.plate_mark_stroke_m = c["plate_mark_stroke_m"].positive();
    if (c.has("plate_bend_m")) {
      d.plate_bend_m = c["plate_bend_m"].number();
      if (std::abs(d.plate_bend_m) > 0.005) c["plate_bend_m"].fail("must be within +-0.005 m");
    }
  }
  if (top.has("imaging")) {
    const Node m = top["imaging"];
    Imaging& im = s.imaging;
    if (m.has("psf_sigma_px")) im.psf_sigma_px = m["psf_sigma_px"].non_negative();
    if (m.has("read_noise_grey")) im.read_noise_grey = m["read_noise_grey"].non_negative();
    if (m.has("shot_noise")) im.shot_noise = m["shot_noise"].boolean();
    if (m.has("electrons_per_grey")) im.electrons_per_grey = m["electrons_per_grey"].positive();
    if (m.has("gain_grey")) im.gain_grey = m["gain_grey"].positive();
    if (m.has("offset_grey")) im.offset_grey = m["offset_grey"].non_negative();
    if (m.has("vignetting")) {
      im.vignetting = m["vignetting"].non_negative();
      if (im.vignetting >= 1.0) m["vignetting"].fail("must be below 1");
    }
    if (m.has("motion_blur_px")) im.motion_blur_px = m["motion_blur_px"].non_negative();
    if (m.has("motion_blur_angle_rad")) im.motion_blur_angle_rad = m["motion_blur_angle_rad"].number();
    if (m.has("bits") && m["bits"].integer(1) != 8) m["bits"].fail("only 8-bit images are supported");
    if (m.has("illumination_ratio")) {
      im.illumination_ratio = m["illumination_ratio"].positive();
      if (im.illumination_ratio < 1.0) m["illumination_ratio"].fail("brightest : darkest is at least 1");
    }
    if (m.has("illumination_angle_rad")) im.illumination_angle_rad = m["illumination_angle_rad"].number();
    if (m.has("shadow_depth")) {
      im.shadow_depth = m["shadow_depth"].non_negative();
      if (im.shadow_depth >= 1.0) m["shadow_depth"].fail("must be below 1");
    }
    if (m.has("shadow_position")) im.shadow_position = m["shadow_position"].number();
    if (m.has("shadow_width_px")) im.shadow_width_px = m["shadow_width_px"].positive();
    if (m.has("shadow_angle_rad")) im.shadow_angle_rad = m["shadow_angle_rad"].number();
    if (m.has("gamma")) im.gamma = m["gamma"].positive();
    if (m.has("auto_exposure_grey")) {
      im.auto_exposure_grey = m["auto_exposure_grey"].non_negative();
      if (im.auto_exposure_grey > 255.0) m["auto_exposure_grey"].fail("must be at most 255");
    }
    if (m.has("jpeg_quality")) {
      im.jpeg_quality = m["jpeg_quality"].integer(0);
      if (im.jpeg_quality > 100) m["jpeg_quality"].fail("must be in [1, 100], or 0 for none");
    }
  }

  const Node noise = top["noise"];
  s.corner_sigma_px = noise["corner_sigma_px"].non_negative();
  if (noise.has("pcc_corner_cov_scale")) s.pcc_corner_cov_scale = noise["pcc_corner_cov_scale"].positive();
  if (noise.has("disc_focal_excess_variance"))
    s.disc_focal_excess_variance = noise["disc_focal_excess_variance"].non_negative();

  const Node cases = top["cases"];
  for (size_t i = 0; i < cases.size(); ++i) s.cases.push_back(read_case(cases.at(i)));
  if (s.cases.empty()) cases.fail("needs at least one case");

  // With finger geometry given, every point must be a corner of a fingertip face.
  if (top.has("fingers")) {
    const double a = 0.5 * s.fingers.opening_m, b = a + s.fingers.thickness_m, h = 0.5 * s.fingers.depth_m;
    for (size_t i = 0; i < s.gripper_points.size(); ++i) {
      const Eigen::Vector3d& p = s.gripper_points[i].in_gripper;
      const bool on_x = std::abs(std::abs(p.x()) - a) < 1e-9 || std::abs(std::abs(p.x()) - b) < 1e-9;
      if (!on_x || std::abs(std::abs(p.y()) - h) > 1e-9 || std::abs(p.z()) > 1e-9)
        throw ScenarioError(path + ": gripper point '" + s.gripper_points[i].name +
                            "' is not a fingertip corner of the fingers given under 'fingers'");
    }
  }

  // Every gripper point must be imaged by the undisturbed camera.
  const Eigen::Isometry3d cg = s.mount.cam_from_gripper();
  for (const auto& g : s.gripper_points) {
    const auto px = project(s.camera, cg * g.in_gripper);
    if (!px || !s.camera.in_image(*px))
      throw ScenarioError(path + ": gripper point '" + g.name +
                          "' is not in the image of the mounted camera");
  }
  return s;
}

}  // namespace selfview
