#include "selfview/calib/files.h"

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include <Eigen/SVD>

#include "selfview/io.h"
#include "file_reader.h"

namespace selfview {

namespace {

using calib_files::open_reader;
using calib_files::Reader;

/// Shortest text that reads back as the same double.
std::string num(double v) {
  if (!std::isfinite(v)) throw FileError("internal: refusing to write a non-finite number");
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  std::string s(buf, r.ptr);
  // YAML needs a number to look like one: "1e-05" and "3" are fine as they are.
  return s;
}

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out + "\"";
}

std::string list(const Eigen::VectorXd& v) {
  std::string s = "[";
  for (int i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v(i));
  return s + "]";
}

std::string matrix_rows(const Eigen::MatrixXd& m) {
  Eigen::VectorXd v(m.size());
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) v(r * m.cols() + c) = m(r, c);
  return list(v);
}

std::string transform(const Eigen::Isometry3d& T) { return matrix_rows(T.matrix()); }

void check_finite(const std::string& path, const std::string& key, double v) {
  if (!std::isfinite(v)) throw FileError(path + ": key '" + key + "': refusing to write a non-finite value");
}

const std::regex& name_re() {
  static const std::regex re("[A-Za-z_][A-Za-z0-9_.-]*");
  return re;
}

// ---------------------------------------------------------------- gripper points
void write_points(std::ostringstream& o, const std::vector<GripperPoint>& pts, const std::string& indent) {
  for (const GripperPoint& g : pts) {
    o << indent << "- {name: " << g.name << ", xyz_m: " << list(g.in_gripper) << (g.inner ? ", inner: true" : "")
      << "}\n";
  }
}

std::vector<GripperPoint> read_points(const Reader& pts) {
  std::vector<GripperPoint> out;
  for (size_t i = 0; i < pts.size(); ++i) {
    GripperPoint g;
    g.name = pts.at(i)["name"].str();
    if (!std::regex_match(g.name, name_re()))
      pts.at(i)["name"].fail("a point name is letters, digits, '_', '-', '.', got '" + g.name + "'");
    g.in_gripper = pts.at(i)["xyz_m"].vec3();
    g.inner = pts.at(i).has("inner") && pts.at(i)["inner"].boolean();
    for (const auto& other : out)
      if (other.name == g.name) pts.at(i)["name"].fail("duplicate point name '" + g.name + "'");
    out.push_back(g);
  }
  std::stable_partition(out.begin(), out.end(), [](const GripperPoint& g) { return g.inner; });
  const auto inner = std::count_if(out.begin(), out.end(), [](const GripperPoint& g) { return g.inner; });
  if (inner != 0 && inner != 4)
    pts.fail("exactly four points (the fingertip rectangle) may be marked inner, got " + std::to_string(inner));
  return out;
}

void check_points(const std::string& path, const std::vector<GripperPoint>& pts) {
  std::set<std::string> names;
  for (const GripperPoint& g : pts) {
    if (!std::regex_match(g.name, name_re()))
      throw FileError(path + ": gripper point name '" + g.name + "' is not a plain identifier");
    if (!names.insert(g.name).second) throw FileError(path + ": duplicate gripper point '" + g.name + "'");
    for (int k = 0; k < 3; ++k) check_finite(path, "points." + g.name, g.in_gripper(k));
  }
}

CameraModel read_camera_model(const Reader& r) {
  CameraModel c;
  c.width = r["width"].integer(1);
  c.height = r["height"].integer(1);
  c.fx = r["fx"].positive();
  c.fy = r["fy"].positive();
  c.cx = r["cx"].number();
  c.cy = r["cy"].number();
  if (!r.has("kdu") && !r.has("kappa_px2")) r.fail("give kdu (or kappa_px2)");
  if (r.has("kdu")) {
    c.kdu = r["kdu"].number();
    if (r.has("kappa_px2")) {
      const double k = r["kappa_px2"].number();
      if (std::abs(k * c.fx * c.fx - c.kdu) > 1e-9 * (std::abs(c.kdu) + 1e-12))
        r["kappa_px2"].fail("disagrees with kdu (kdu = kappa_px2 * fx^2): " + num(k) + " vs " +
                            num(c.kdu / (c.fx * c.fx)));
    }
  } else {
    c.kdu = r["kappa_px2"].number() * c.fx * c.fx;
  }
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    r.fail(e.what());
  }
  return c;
}

void write_camera_model(std::ostringstream& o, const CameraModel& c, const std::string& indent) {
  o << indent << "width: " << c.width << "\n"
    << indent << "height: " << c.height << "\n"
    << indent << "fx: " << num(c.fx) << "          # pixels\n"
    << indent << "fy: " << num(c.fy) << "\n"
    << indent << "cx: " << num(c.cx) << "          # pixels, (0,0) = centre of the top-left pixel\n"
    << indent << "cy: " << num(c.cy) << "\n"
    << indent << "kappa_px2: " << num(c.kappa_px2()) << "   # undistorted = distorted (1 + kappa r^2), r in pixels\n"
    << indent << "kdu: " << num(c.kdu) << "         # the same in normalised coordinates (ViSP kdu = kappa_px2 fx^2)\n";
}

void check_camera(const std::string& path, const CameraModel& c) {
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw FileError(path + ": " + e.what());
  }
}

}  // namespace

// ------------------------------------------------------------------ camera.yaml
CameraFile load_camera_file(const std::string& path) {
  const Reader top = open_reader(path, "camera");
  top.check_version(kCalibFileVersion);
  CameraFile f;
  f.camera = read_camera_model(top);
  f.views = top.has("views") ? top["views"].integer(0) : 0;
  if (top.has("rms_px")) f.rms_px = top["rms_px"].non_negative();
  if (top.has("std")) {
    const Reader s = top["std"];
    static const std::set<std::string> known = {"fx", "fy", "cx", "cy", "kdu", "kappa_px2"};
    for (const std::string& k : s.keys()) {
      if (!known.count(k)) s[k].fail("unknown parameter (known: fx, fy, cx, cy, kdu, kappa_px2)");
      f.std[k] = s[k].non_negative();
    }
  }
  if (top.has("covariance")) f.covariance = top["covariance"].covariance(5);
  if (top.has("per_view_rms_px")) {
    const Reader p = top["per_view_rms_px"];
    for (size_t i = 0; i < p.size(); ++i) f.per_view_rms_px.push_back(p.at(i).non_negative());
  }
  if (top.has("per_view")) {
    const Reader p = top["per_view"];
    for (size_t i = 0; i < p.size(); ++i) {
      CameraView v;
      const Reader e = p.at(i);
      if (e.has("image")) v.image = e["image"].str();
      if (e.has("points")) v.points = e["points"].integer(0);
      v.rms_px = e["rms_px"].non_negative();
      v.cam_from_plate = e["cam_from_plate"].transform();
      f.per_view.push_back(v);
    }
  }
  if (top.has("fixed")) {
    const Reader p = top["fixed"];
    for (size_t i = 0; i < p.size(); ++i) f.fixed.push_back(p.at(i).str());
  }
  if (top.has("pattern")) f.pattern = top["pattern"].str();
  if (top.has("source")) f.source = top["source"].str();
  return f;
}

void save_camera_file(const std::string& path, const CameraFile& f) {
  check_camera(path, f.camera);
  if (f.views < 0) throw FileError(path + ": views must be >= 0");
  std::ostringstream o;
  o << "# selfview camera calibration (config/README.md). SI units; pixels for the image.\n"
    << "version: " << f.version << "\n";
  if (!f.source.empty()) o << "source: " << quoted(f.source) << "\n";
  if (!f.pattern.empty()) o << "pattern: " << quoted(f.pattern) << "\n";
  write_camera_model(o, f.camera, "");
  o << "views: " << f.views << "\n";
  if (std::isfinite(f.rms_px)) o << "rms_px: " << num(f.rms_px) << "\n";
  if (!f.fixed.empty()) {
    o << "fixed: [";
    for (size_t i = 0; i < f.fixed.size(); ++i) o << (i ? ", " : "") << f.fixed[i];
    o << "]\n";
  }
  if (!f.std.empty()) {
    o << "std:                  # one standard deviation, same units as the parameter\n";
    for (const auto& [k, v] : f.std) {
      check_finite(path, "std." + k, v);
      o << "  " << k << ": " << num(v) << "\n";
    }
  }
  if (f.covariance) {
    if (!f.covariance->allFinite()) throw FileError(path + ": key 'covariance': refusing to write a non-finite value");
    o << "covariance: " << matrix_rows(*f.covariance) << "   # 5x5 row-major, (fx fy cx cy kdu)\n";
  }
  if (!f.per_view_rms_px.empty()) {
    for (double v : f.per_view_rms_px) check_finite(path, "per_view_rms_px", v);
    o << "per_view_rms_px: " << list(Eigen::Map<const Eigen::VectorXd>(f.per_view_rms_px.data(),
                                                                      Eigen::Index(f.per_view_rms_px.size())))
      << "\n";
  }
  if (!f.per_view.empty()) {
    o << "per_view:             # cam_from_plate: 4x4 row-major, metres\n";
    for (const CameraView& v : f.per_view) {
      check_finite(path, "per_view.rms_px", v.rms_px);
      if (!v.cam_from_plate.matrix().allFinite()) throw FileError(path + ": per_view: non-finite cam_from_plate");
      o << "  - image: " << quoted(v.image) << "\n"
        << "    points: " << v.points << "\n"
        << "    rms_px: " << num(v.rms_px) << "\n"
        << "    cam_from_plate: " << transform(v.cam_from_plate) << "\n";
    }
  }
  write_file_atomic(path, o.str());
}

// ------------------------------------------------------------------ gripper.yaml
GripperPoint fingertip_corner(const std::string& name, const Fingers& fg) {
  static const std::regex re("(inner|outer)_(left|right)_(front|back)");
  std::smatch m;
  if (!std::regex_match(name, m, re))
    throw std::invalid_argument("fingertip corner '" + name +
                                "': expected {inner|outer}_{left|right}_{front|back}");
  const double a = 0.5 * fg.opening_m, b = a + fg.thickness_m, h = 0.5 * fg.depth_m;
  GripperPoint g;
  g.name = name;
  g.inner = m[1] == "inner";
  const double x = g.inner ? a : b;
  g.in_gripper = Eigen::Vector3d(m[2] == "left" ? -x : x, m[3] == "front" ? -h : h, 0.0);
  return g;
}

std::vector<GripperPoint> nominal_gripper_points(const GripperFile& f) {
  if (!f.points.empty()) return f.points;
  std::vector<GripperPoint> out;
  for (const std::string& n : f.corners) out.push_back(fingertip_corner(n, f.fingers));
  std::stable_partition(out.begin(), out.end(), [](const GripperPoint& g) { return g.inner; });
  return out;
}

GripperFile load_gripper_file(const std::string& path) {
  const Reader top = open_reader(path, "gripper");
  top.check_version(kCalibFileVersion);
  GripperFile f;
  const Reader fg = top["fingers"];
  f.fingers.opening_m = fg["opening_m"].positive();
  f.fingers.thickness_m = fg["thickness_m"].positive();
  f.fingers.depth_m = fg["depth_m"].positive();
  f.fingers.length_m = fg["length_m"].positive();
  if (fg.has("edge_radius_m")) {
    const double r = fg["edge_radius_m"].non_negative();
    const std::string problem = edge_radius_problem(f.fingers, r);
    if (!problem.empty()) fg["edge_radius_m"].fail(problem);
    f.fingers.edge_radius_m = r;
  }
  if (top.has("points")) f.points = read_points(top["points"]);
  if (top.has("corners")) {
    const Reader c = top["corners"];
    std::set<std::string> seen;
    for (size_t i = 0; i < c.size(); ++i) {
      const std::string n = c.at(i).str();
      try {
        fingertip_corner(n, f.fingers);
      } catch (const std::invalid_argument& e) {
        c.at(i).fail(e.what());
      }
      if (!seen.insert(n).second) c.at(i).fail("duplicate corner '" + n + "'");
      f.corners.push_back(n);
    }
  }
  if (f.points.empty()) {
    if (f.corners.empty())
      top.fail("give 'points' (with gripper coordinates) or 'corners' (names; coordinates inferred from the rectangle)");
    int inner = 0;
    for (const auto& n : f.corners) inner += n.rfind("inner_", 0) == 0;
    if (inner != 4)
      top["corners"].fail("inferring the gripper points needs the four inner corners (the rectangle), got " +
                          std::to_string(inner));
  }
  if (top.has("nominal_cam_from_gripper")) f.nominal_cam_from_gripper = top["nominal_cam_from_gripper"].transform();
  return f;
}

void save_gripper_file(const std::string& path, const GripperFile& f) {
  check_points(path, f.points);
  for (const auto& n : f.corners) fingertip_corner(n, f.fingers);
  if (f.points.empty() && f.corners.empty()) throw FileError(path + ": a gripper file needs points or corners");
  std::ostringstream o;
  o << "# selfview gripper (config/README.md). Gripper frame: origin = TCP, x along the jaw,\n"
    << "# z along the approach, x-y = the fingertips' contact plane. Metres.\n"
    << "version: " << f.version << "\n"
    << "fingers:\n"
    << "  opening_m: " << num(f.fingers.opening_m) << "\n"
    << "  thickness_m: " << num(f.fingers.thickness_m) << "\n"
    << "  depth_m: " << num(f.fingers.depth_m) << "\n"
    << "  length_m: " << num(f.fingers.length_m) << "\n";
  if (f.fingers.edge_radius_m != 0.0) {
    const std::string problem = edge_radius_problem(f.fingers, f.fingers.edge_radius_m);
    if (!problem.empty()) throw FileError(path + ": fingers.edge_radius_m " + problem);
    o << "  edge_radius_m: " << num(f.fingers.edge_radius_m) << "\n";
  }
  if (!f.points.empty()) {
    o << "points:\n";
    write_points(o, f.points, "  ");
  }
  if (!f.corners.empty()) {
    o << "corners: [";
    for (size_t i = 0; i < f.corners.size(); ++i) o << (i ? ", " : "") << f.corners[i];
    o << "]\n";
  }
  if (f.nominal_cam_from_gripper) {
    if (!f.nominal_cam_from_gripper->matrix().allFinite())
      throw FileError(path + ": key 'nominal_cam_from_gripper': refusing to write a non-finite value");
    o << "nominal_cam_from_gripper: " << transform(*f.nominal_cam_from_gripper) << "   # 4x4 row-major, rough\n";
  }
  write_file_atomic(path, o.str());
}

// ------------------------------------------------------------------ hand_eye.yaml
HandEyeFile load_hand_eye_file(const std::string& path) {
  const Reader top = open_reader(path, "hand-eye");
  top.check_version(kCalibFileVersion);
  HandEyeFile f;
  f.cam_from_gripper = top["cam_from_gripper"].transform();
  f.covariance = top["covariance"].covariance(6);
  f.tcp_covariance_m2 = top["tcp_covariance_m2"].covariance(3);
  f.rms_px = top["rms_px"].non_negative();
  if (top.has("gripper_points")) f.gripper_points = read_points(top["gripper_points"]);
  if (top.has("image")) f.image = top["image"].str();
  if (top.has("method")) f.method = top["method"].str();
  if (top.has("source")) f.source = top["source"].str();
  if (top.has("camera")) f.camera = read_camera_model(top["camera"]);
  if (top.has("cam_from_plate")) f.cam_from_plate = top["cam_from_plate"].transform();
  return f;
}

void save_hand_eye_file(const std::string& path, const HandEyeFile& f) {
  if (!f.cam_from_gripper.matrix().allFinite())
    throw FileError(path + ": key 'cam_from_gripper': refusing to write a non-finite value");
  if (!f.covariance.allFinite()) throw FileError(path + ": key 'covariance': refusing to write a non-finite value");
  if (!f.tcp_covariance_m2.allFinite())
    throw FileError(path + ": key 'tcp_covariance_m2': refusing to write a non-finite value");
  check_finite(path, "rms_px", f.rms_px);
  check_points(path, f.gripper_points);
  if (f.camera) check_camera(path, *f.camera);
  std::ostringstream o;
  o << "# selfview hand-eye calibration (config/README.md). Metres, radians.\n"
    << "version: " << f.version << "\n";
  if (!f.source.empty()) o << "source: " << quoted(f.source) << "\n";
  if (!f.method.empty()) o << "method: " << f.method << "\n";
  o << "image: " << quoted(f.image) << "\n"
    << "cam_from_gripper: " << transform(f.cam_from_gripper) << "   # 4x4 row-major\n"
    << "rms_px: " << num(f.rms_px) << "\n"
    << "# TCP (gripper origin) position in the camera frame, m^2; sqrt of the diagonal = std per camera axis\n"
    << "tcp_covariance_m2: " << matrix_rows(f.tcp_covariance_m2) << "\n"
    << "# 6x6 row-major, tangent [rotation rad x,y,z; translation m x,y,z] in the camera frame,\n"
    << "# true cam_from_gripper = Exp(xi) * cam_from_gripper (left perturbation)\n"
    << "covariance: " << matrix_rows(f.covariance) << "\n";
  if (f.cam_from_plate) o << "cam_from_plate: " << transform(*f.cam_from_plate) << "   # the plate in the image\n";
  if (!f.gripper_points.empty()) {
    o << "gripper_points:\n";
    write_points(o, f.gripper_points, "  ");
  }
  if (f.camera) {
    o << "camera:               # the camera this result belongs to\n";
    write_camera_model(o, *f.camera, "  ");
  }
  write_file_atomic(path, o.str());
}

// ------------------------------------------------------------------ scenario export
GripperFile gripper_file_from_scenario(const Scenario& s) {
  GripperFile g;
  g.points = s.gripper_points;
  g.fingers = s.fingers;
  g.nominal_cam_from_gripper = s.mount.cam_from_gripper();
  return g;
}

Scenario front_end_scenario(const CameraModel& camera, const std::vector<GripperPoint>& points,
                            const Fingers& fingers) {
  Scenario s;
  s.name = "front-end";
  s.camera = camera;
  s.gripper_points = points;
  std::stable_partition(s.gripper_points.begin(), s.gripper_points.end(),
                        [](const GripperPoint& g) { return g.inner; });
  s.fingers = fingers;
  return s;
}

ExportedConfig export_scenario_config(const Scenario& s, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw FileError(dir + ": cannot create the output directory: " + ec.message());
  ExportedConfig out;
  out.camera = (fs::path(dir) / "camera.yaml").string();
  out.gripper = (fs::path(dir) / "gripper.yaml").string();
  out.hand_eye = (fs::path(dir) / "hand_eye.yaml").string();

  CameraFile c;
  c.camera = s.camera;
  c.source = "scenario " + s.file + " (ground truth, not calibrated)";
  save_camera_file(out.camera, c);

  save_gripper_file(out.gripper, gripper_file_from_scenario(s));

  HandEyeFile h;
  h.cam_from_gripper = s.mount.cam_from_gripper();
  h.gripper_points = s.gripper_points;
  h.method = "scenario";
  h.source = "scenario " + s.file + " (ground truth mount)";
  h.camera = s.camera;
  save_hand_eye_file(out.hand_eye, h);
  return out;
}

}  // namespace selfview
