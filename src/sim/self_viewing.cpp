#include "selfview/sim/self_viewing.h"

#include <cmath>

#include "selfview/camera.h"
#include "selfview/lie.h"
#include "selfview/sim/imaging.h"

namespace selfview::sim {

const char* to_string(ShotKind k) {
  switch (k) {
    case ShotKind::kPcc: return "pcc";
    case ShotKind::kPlate: return "plate";
    case ShotKind::kOnline: return "online";
  }
  return "unknown";
}

SelfViewSimulator::SelfViewSimulator(const Scenario& scenario, RenderOptions options)
    : scenario_(scenario),
      renderer_(scenario.camera,
                [&] {
                  options.psf_sigma_px = scenario.imaging.psf_sigma_px;
                  return options;
                }()),
      exposure_([&] {
        Imaging im = scenario.imaging;
        im.psf_sigma_px = 0.0;  // applied by the renderer
        return im;
      }()),
      table_texture_(make_table_texture(scenario.seed ^ 0x7ab1eULL, 512, scenario.scene.table_texture)) {}

Eigen::Vector3d SelfViewSimulator::plate_centre() const {
  const Plate& p = scenario_.plate;
  return {0.5 * (p.cols - 1) * p.pitch_m, 0.5 * (p.rows - 1) * p.pitch_m, 0.0};
}

namespace {
Eigen::Isometry3d translated(const Eigen::Isometry3d& T, const Eigen::Vector3d& t) {
  Eigen::Isometry3d out = T;
  out.translation() += T.linear() * t;
  return out;
}
}  // namespace

Shot SelfViewSimulator::pcc_shot(double angle_rad, const Eigen::Vector2d& tcp_offset_m, std::uint64_t seed,
                                 const std::optional<Disturbance>& disturbance) const {
  Shot s;
  s.kind = ShotKind::kPcc;
  s.seed = seed;
  s.disturbance = disturbance;
  s.cam_from_gripper = scenario_.mount.cam_from_gripper();
  if (disturbance) s.cam_from_gripper = disturbance->cam_new_from_cam * s.cam_from_gripper;
  // Eq 7: a planar motion; the TCP near the plate centre (inside the fingertips' hull).
  Eigen::Isometry3d plate_from_gripper = Eigen::Isometry3d::Identity();
  plate_from_gripper.linear() = Eigen::AngleAxisd(angle_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  plate_from_gripper.translation() = plate_centre() + Eigen::Vector3d(tcp_offset_m.x(), tcp_offset_m.y(), 0.0);
  s.cam_from_plate = s.cam_from_gripper * plate_from_gripper.inverse();
  return s;
}

Shot SelfViewSimulator::random_pcc_shot(std::mt19937_64& rng, const std::optional<Disturbance>& d) const {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double angle = 15.0 * M_PI / 180.0 * u(rng);
  const Eigen::Vector2d off(0.003 * u(rng), 0.003 * u(rng));
  return pcc_shot(angle, off, rng(), d);
}

Shot SelfViewSimulator::plate_shot(const Eigen::Isometry3d& cam_from_plate, std::uint64_t seed) const {
  Shot s;
  s.kind = ShotKind::kPlate;
  s.has_gripper = false;
  s.cam_from_plate = cam_from_plate;
  s.seed = seed;
  return s;
}

Shot SelfViewSimulator::random_plate_shot(std::mt19937_64& rng) const {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double tilt = 35.0 * M_PI / 180.0 * std::sqrt(u(rng));
  const double azimuth = 2.0 * M_PI * u(rng);
  const double roll = (u(rng) - 0.5) * 30.0 * M_PI / 180.0;
  const double dist = 0.11 + 0.06 * u(rng);
  const Eigen::Vector3d z(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth), std::cos(tilt));
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z * z.x();
  x = so3_exp(z * roll) * x.normalized();
  const Eigen::Vector3d y = z.cross(x);
  const Eigen::Vector3d aim = plate_centre() + Eigen::Vector3d(0.01 * (u(rng) - 0.5), 0.01 * (u(rng) - 0.5), 0.0);
  Eigen::Isometry3d plate_from_cam = Eigen::Isometry3d::Identity();
  plate_from_cam.linear() << x, y, z;
  plate_from_cam.translation() = aim - dist * z;
  return plate_shot(plate_from_cam.inverse(), rng());
}

Shot SelfViewSimulator::online_shot(std::uint64_t seed, const std::optional<Disturbance>& disturbance) const {
  Shot s;
  s.kind = ShotKind::kOnline;
  s.has_plate = false;
  s.seed = seed;
  s.disturbance = disturbance;
  s.cam_from_gripper = scenario_.mount.cam_from_gripper();
  if (disturbance) s.cam_from_gripper = disturbance->cam_new_from_cam * s.cam_from_gripper;
  return s;
}

Disturbance SelfViewSimulator::draw_disturbance(size_t case_index, std::mt19937_64& rng, double fraction) const {
  const DisturbanceCase& c = scenario_.cases.at(case_index);
  const DisturbanceDraw draw = selfview::draw_disturbance(c, scenario_.mount.cam_from_gripper().translation(), rng);
  Disturbance d;
  d.case_name = c.name;
  d.axis_in_cam = draw.axis_in_cam;
  d.angle_rad = draw.angle_rad * fraction;
  d.cam_new_from_cam = disturbance_cam_new_from_cam(d.axis_in_cam, c.pivot_in_cam, d.angle_rad);
  return d;
}

Scene SelfViewSimulator::scene(const Shot& shot) const {
  const SceneSettings& cfg = scenario_.scene;
  Scene sc;
  sc.lighting.to_light_in_cam = cfg.to_light_in_cam;
  sc.lighting.ambient = cfg.ambient;
  sc.background = 0.05f;

  PlaneMaterial table;
  table.kind = PlaneMaterial::Kind::kTexture;
  table.albedo = float(cfg.table_albedo);
  table.texture = table_texture_;
  table.texture_period_m = 0.16;

  if (shot.has_plate) {
    const Plate& p = scenario_.plate;
    Plane plate;
    plate.cam_from_plane = shot.cam_from_plate;
    plate.x_min = -cfg.plate_margin_m;
    plate.y_min = -cfg.plate_margin_m;
    plate.x_max = (p.cols - 1) * p.pitch_m + cfg.plate_margin_m;
    plate.y_max = (p.rows - 1) * p.pitch_m + cfg.plate_margin_m;
    plate.material.kind = PlaneMaterial::Kind::kDiscGrid;
    plate.material.albedo = float(cfg.plate_albedo);
    plate.material.disc_albedo = float(cfg.disc_albedo);
    plate.material.cols = p.cols;
    plate.material.rows = p.rows;
    plate.material.pitch = p.pitch_m;
    plate.material.disc_radius = 0.5 * p.disc_diameter_m * (1.0 + cfg.ink_bleed);
    plate.bend_m = cfg.plate_bend_m;
    if (cfg.plate_marks != "none") {
      plate.material.marks = make_plate_marks(
          p.cols, p.rows, p.pitch_m, plate.material.disc_radius, cfg.plate_mark_clearance_m,
          cfg.plate_mark_stroke_m, cfg.plate_marks != "lines", cfg.plate_marks != "digits");
      plate.material.mark_half_width_m = 0.5 * cfg.plate_mark_stroke_m;
    }
    sc.planes.push_back(plate);
    // The table under the foam block that carries the plate.
    Plane below;
    below.cam_from_plane = translated(shot.cam_from_plate, Eigen::Vector3d(0, 0, cfg.plate_table_gap_m));
    below.material = table;
    sc.planes.push_back(below);
  } else {
    Plane t;
    t.cam_from_plane = translated(shot.cam_from_gripper, Eigen::Vector3d(0, 0, cfg.table_distance_m));
    t.material = table;
    sc.planes.push_back(t);
  }

  if (shot.has_gripper) {
    const Fingers& f = scenario_.fingers;
    const double a = 0.5 * f.opening_m, b = a + f.thickness_m, h = 0.5 * f.depth_m;
    for (int side : {-1, 1}) {
      Box finger;
      finger.cam_from_box = shot.cam_from_gripper;
      finger.lo = Eigen::Vector3d(side > 0 ? a : -b, -h, -f.length_m);
      finger.hi = Eigen::Vector3d(side > 0 ? b : -a, h, 0.0);
      for (float& al : finger.albedo) al = float(cfg.finger_albedo);
      finger.edge_radius_m = f.edge_radius_m;
      finger.specular = cfg.finger_specular;
      finger.shininess = cfg.finger_shininess;
      sc.boxes.push_back(finger);
    }
    if (shot.kind == ShotKind::kOnline && cfg.object) {
      Box obj;
      obj.cam_from_box = shot.cam_from_gripper;
      obj.lo = cfg.object_centre_in_gripper_m - 0.5 * cfg.object_size_m;
      obj.hi = cfg.object_centre_in_gripper_m + 0.5 * cfg.object_size_m;
      for (float& al : obj.albedo) al = float(cfg.object_albedo);
      sc.boxes.push_back(obj);
    }
  }
  return sc;
}

std::vector<bool> SelfViewSimulator::visible(const Scene& scene, const std::vector<Eigen::Vector3d>& points) const {
  const std::vector<double> hits = renderer_.cast(scene, points);
  std::vector<bool> out(points.size());
  for (size_t i = 0; i < points.size(); ++i)
    out[i] = points[i].z() > 0.0 && hits[i] >= points[i].norm() * (1.0 - 1e-5);
  return out;
}

FrameTruth SelfViewSimulator::truth(const Shot& shot) const {
  FrameTruth t;
  t.shot = shot;
  const Scene sc = scene(shot);
  const CameraModel& cam = scenario_.camera;
  // Every point whose visibility is needed, cast against the scene at once.
  std::vector<Eigen::Vector3d> points;
  if (shot.has_gripper)
    for (const GripperPoint& g : scenario_.gripper_points) points.push_back(shot.cam_from_gripper * g.in_gripper);
  constexpr int kRim = 16;  // a disc is visible when its centre and these rim points are
  const Plate& pl = scenario_.plate;
  const size_t first_disc = points.size();
  if (shot.has_plate) {
    // On the plate's surface (bent or flat, sc.planes[0]), the printed radius.
    const Plane& plate = sc.planes[0];
    const double r = plate.material.disc_radius;
    for (int row = 0; row < pl.rows; ++row)
      for (int col = 0; col < pl.cols; ++col) {
        const double x = col * pl.pitch_m, y = row * pl.pitch_m;
        points.push_back(plate.surface_point(x, y));
        for (int k = 0; k < kRim; ++k) {
          const double a = 2.0 * M_PI * k / kRim;
          points.push_back(plate.surface_point(x + r * std::cos(a), y + r * std::sin(a)));
        }
      }
  }
  // Whether the rim's blurred step is in view too (DiscTruth::whole): kWhole
  // points on the rim and as many beyond it by the blur's reach.
  constexpr int kWhole = 64;
  const size_t first_whole = points.size();
  if (shot.has_plate) {
    const Plane& plate = sc.planes[0];
    const double r = plate.material.disc_radius;
    const Imaging& im = scenario_.imaging;
    const double blur_px = std::sqrt(im.psf_sigma_px * im.psf_sigma_px + (1.0 + im.motion_blur_px * im.motion_blur_px) / 12.0);
    const double reach_px = 2.0 * blur_px + 0.5;
    for (int row = 0; row < pl.rows; ++row)
      for (int col = 0; col < pl.cols; ++col) {
        const double x = col * pl.pitch_m, y = row * pl.pitch_m;
        // The rim's scale in the image: the shorter of two radii's images (the foreshortened one).
        const auto c = project(cam, plate.surface_point(x, y));
        const auto a = project(cam, plate.surface_point(x + r, y)), b = project(cam, plate.surface_point(x, y + r));
        const double r_px = c && a && b ? std::min((*a - *c).norm(), (*b - *c).norm()) : 0.0;
        const double beyond = r_px > 0.0 ? r * (1.0 + reach_px / r_px) : 1e3;  // none: not whole
        for (int k = 0; k < kWhole; ++k) {
          const double t = 2.0 * M_PI * k / kWhole;
          points.push_back(plate.surface_point(x + r * std::cos(t), y + r * std::sin(t)));
          points.push_back(plate.surface_point(x + beyond * std::cos(t), y + beyond * std::sin(t)));
        }
      }
  }
  const std::vector<bool> seen = visible(sc, points);
  const auto imaged = [&](size_t i, Eigen::Vector2d* px) {
    const auto p = project(cam, points[i]);
    if (p && px) *px = *p;
    return p && cam.in_image(*p) && seen[i];
  };
  if (shot.has_gripper) {
    for (size_t i = 0; i < scenario_.gripper_points.size(); ++i) {
      CornerTruth c;
      c.name = scenario_.gripper_points[i].name;
      c.visible = imaged(i, &c.px);
      t.corners.push_back(c);
    }
  }
  if (shot.has_plate) {
    size_t i = first_disc;
    for (int row = 0; row < pl.rows; ++row)
      for (int col = 0; col < pl.cols; ++col, i += 1 + kRim) {
        DiscTruth d;
        d.col = col;
        d.row = row;
        bool ok = imaged(i, &d.px);
        for (int k = 1; ok && k <= kRim; ++k) ok = imaged(i + size_t(k), nullptr);
        d.visible = ok;
        const size_t w0 = first_whole + size_t(2 * kWhole) * t.discs.size();
        for (size_t k = 0; ok && k < size_t(2 * kWhole); ++k) ok = imaged(w0 + k, nullptr);
        d.whole = ok;
        t.discs.push_back(d);
      }
  }
  return t;
}

Frame SelfViewSimulator::render(const Shot& shot, RenderStats* stats, cv::Mat* expected_grey) const {
  Frame f;
  std::vector<float> radiance;
  renderer_.render(scene(shot), &radiance, stats);
  f.image = expose(scenario_.camera, radiance, exposure_, shot.seed, expected_grey);
  f.truth = truth(shot);
  return f;
}

nlohmann::json matrix_json(const Eigen::Isometry3d& T) {
  nlohmann::json m = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) m.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
  return m;
}

nlohmann::json to_json(const FrameTruth& t, const std::string& image_file) {
  nlohmann::json j;
  j["image"] = image_file;
  j["kind"] = to_string(t.shot.kind);
  j["seed"] = t.shot.seed;
  j["cam_from_gripper"] = t.shot.has_gripper ? matrix_json(t.shot.cam_from_gripper) : nlohmann::json(nullptr);
  j["cam_from_plate"] = t.shot.has_plate ? matrix_json(t.shot.cam_from_plate) : nlohmann::json(nullptr);
  j["corners"] = nlohmann::json::object();
  for (const auto& c : t.corners) j["corners"][c.name] = {{"px", {c.px.x(), c.px.y()}}, {"visible", c.visible}};
  j["discs"] = nlohmann::json::array();
  for (const auto& d : t.discs) j["discs"].push_back({d.px.x(), d.px.y(), d.visible});
  if (t.shot.disturbance) {
    const Disturbance& d = *t.shot.disturbance;
    j["disturbance"] = {{"case", d.case_name},
                        {"angle_rad", d.angle_rad},
                        {"axis_in_cam", {d.axis_in_cam.x(), d.axis_in_cam.y(), d.axis_in_cam.z()}},
                        {"cam_new_from_cam", matrix_json(d.cam_new_from_cam)}};
  } else {
    j["disturbance"] = nullptr;
  }
  return j;
}

}  // namespace selfview::sim
