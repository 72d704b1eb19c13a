// Off-line calibration commands:
//   selfview export-config SCENARIO --out DIR
//   selfview calibrate-camera --pattern SPEC IMAGE... --out camera.yaml [--json OUT]
//   selfview calibrate-camera --pattern SPEC --bag BAG --topic T [--every N] --out camera.yaml
//   selfview calibrate-hand-eye --camera camera.yaml --plate SPEC --gripper gripper.yaml IMAGE
//                               --out hand_eye.yaml [--json OUT] [--debug-image PNG]
// Every output is written only after the whole command has succeeded.
#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "bag_input.h"
#include "cli_io.h"
#include "commands.h"
#include "selfview/calib/camera_calib.h"
#include "selfview/calib/files.h"
#include "selfview/calib/hand_eye.h"
#include "selfview/detect/plate.h"
#include "selfview/io.h"
#include "selfview/scenario.h"
#include "selfview/sim/self_viewing.h"

namespace {

using nlohmann::json;
using namespace selfview;

using sim::matrix_json;
using cli::read_grey;

json cov_json(const Eigen::MatrixXd& m) {
  json j = json::array();
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) j.push_back(m(r, c));
  return j;
}

json points_json(const std::vector<GripperPoint>& pts) {
  json j = json::array();
  for (const auto& g : pts)
    j.push_back({{"name", g.name}, {"xyz_m", {g.in_gripper.x(), g.in_gripper.y(), g.in_gripper.z()}}, {"inner", g.inner}});
  return j;
}

json estimate_json(const calib::HandEyeEstimate& e, bool single_image) {
  const Eigen::Vector3d sd = e.tcp_covariance_m2.diagonal().cwiseMax(0.0).cwiseSqrt() * 1e3;
  const Eigen::Vector3d rsd = e.covariance.diagonal().head<3>().cwiseMax(0.0).cwiseSqrt() * 180.0 / M_PI;
  json j = {{"cam_from_gripper", matrix_json(e.cam_from_gripper)},
            {"cam_from_plate", matrix_json(e.cam_from_plate)},
            {"plate_from_gripper", matrix_json(e.plate_from_gripper)},
            {"tcp_in_camera_m", {e.cam_from_gripper.translation().x(), e.cam_from_gripper.translation().y(),
                                 e.cam_from_gripper.translation().z()}},
            {"tcp_covariance_m2", cov_json(e.tcp_covariance_m2)},
            {"tcp_std_mm", {sd.x(), sd.y(), sd.z()}},
            {"rotation_std_deg", {rsd.x(), rsd.y(), rsd.z()}},
            {"covariance", cov_json(e.covariance)},
            {"rms_px", e.rms_px},
            {"disc_rms_px", e.disc_rms_px},
            {"corner_rms_px", e.corner_rms_px},
            {"gripper_points", points_json(e.gripper_points)}};
  if (single_image)
    j["camera"] = {{"fx", e.camera.fx}, {"fy", e.camera.fy}, {"kappa_px2", e.camera.kappa_px2()},
                   {"kdu", e.camera.kdu}, {"f_std_px", e.f_std_px}, {"kappa_std_px2", e.kappa_std_px2}};
  return j;
}

struct CameraArgs {
  std::string pattern, out, json_out, bag, topic;
  std::vector<std::string> images;
  int every = 1;
  bool fix_pp = false, fix_aspect = false;
  double huber = 0.0;
};

void run_calibrate_camera(const CameraArgs& a) {
  const detect::PlatePattern pattern = detect::PlatePattern::parse(a.pattern);
  std::vector<cv::Mat> imgs;
  std::vector<std::string> names;
  if (a.images.empty() == a.bag.empty())
    throw std::invalid_argument("give either plate images or --bag BAG --topic TOPIC");
  if (!a.bag.empty()) {
    if (a.topic.empty()) throw std::invalid_argument("--bag needs --topic, the image topic to read");
    cli::for_each_bag_image(a.bag, a.topic, a.every, [&](const cli::BagImage& b) {
      imgs.push_back(b.grey);
      names.push_back(b.name);
    });
  } else {
    for (const auto& p : a.images) imgs.push_back(read_grey(p));
    names = a.images;
  }
  for (size_t i = 1; i < imgs.size(); ++i)
    if (imgs[i].size() != imgs[0].size())
      throw std::invalid_argument(names[i] + ": image size differs from " + names[0] + "'s");
  const int W = imgs[0].cols, H = imgs[0].rows;
  calib::CameraCalibOptions opt;
  opt.fix_principal_point = a.fix_pp;
  opt.fix_aspect = a.fix_aspect;
  opt.huber_px = a.huber;
  // Image files are views the user chose: each must show the plate. A bag's frames are taken
  // as they come: those without the plate (out of view, blurred) are skipped, and said so.
  auto detect_all = [&](const CameraModel* cam, bool skip_missing) {
    std::vector<calib::PlateView> views;
    std::vector<cv::Mat> kept_imgs;
    std::vector<std::string> kept_names;
    for (size_t i = 0; i < imgs.size(); ++i) {
      const detect::PlateDetection d = detect::detect_plate(imgs[i], pattern, {}, cam);
      if (!d.ok()) {
        const std::string why = names[i] + ": the plate " + a.pattern + " was not found: " + *d.rejected;
        if (!skip_missing) throw std::runtime_error(why);
        std::cout << "skipped " << why << "\n";
        continue;
      }
      views.push_back(calib::plate_view(d, pattern, names[i]));
      kept_imgs.push_back(imgs[i]);
      kept_names.push_back(names[i]);
    }
    if (views.empty())
      throw std::runtime_error(a.bag + ": the plate " + a.pattern + " was found in none of the " +
                               std::to_string(imgs.size()) + " images taken from " + a.topic);
    imgs = std::move(kept_imgs);
    names = std::move(kept_names);
    return views;
  };
  std::vector<calib::PlateView> views = detect_all(nullptr, !a.bag.empty());
  calib::CameraCalibResult r = calib::calibrate_camera(views, W, H, opt);
  if (pattern.kind == detect::PlatePattern::Kind::kCircles) {
    // Disc centres: the perspective-bias correction works best with the lens known.
    views = detect_all(&r.camera, false);
    opt.start = r.camera;
    if (!opt.fix_principal_point) opt.start.cx = 0.5 * (W - 1), opt.start.cy = 0.5 * (H - 1);
    if (!opt.fix_aspect) opt.start.fy = opt.start.fx;
    r = calib::calibrate_camera(views, W, H, opt);
  }

  CameraFile f;
  f.camera = r.camera;
  f.rms_px = r.rms_px;
  f.views = int(views.size());
  f.std = r.std;
  f.per_view_rms_px = r.per_view_rms_px;
  f.covariance = r.intrinsics_covariance;
  f.fixed = r.fixed;
  f.pattern = a.pattern;
  f.source = "selfview calibrate-camera";
  json jv = json::array();
  for (size_t i = 0; i < views.size(); ++i) {
    f.per_view.push_back({views[i].name, int(views[i].pixels.size()), r.per_view_rms_px[i], r.cam_from_plate[i]});
    jv.push_back({{"image", views[i].name},
                  {"points", views[i].pixels.size()},
                  {"rms_px", r.per_view_rms_px[i]},
                  {"cam_from_plate", matrix_json(r.cam_from_plate[i])}});
  }
  json j = {{"fx", r.camera.fx},           {"fy", r.camera.fy},
            {"cx", r.camera.cx},           {"cy", r.camera.cy},
            {"kappa_px2", r.camera.kappa_px2()}, {"kdu", r.camera.kdu},
            {"width", W},                  {"height", H},
            {"rms_px", r.rms_px},          {"sigma_px", r.sigma_px},
            {"views", views.size()},       {"per_view_rms_px", r.per_view_rms_px},
            {"std", r.std},                {"fixed", r.fixed},
            {"per_view", jv},              {"pattern", a.pattern}};
  // Both outputs are prepared before either is written.
  save_camera_file(a.out, f);
  if (!a.json_out.empty()) write_file_atomic(a.json_out, j.dump(2) + "\n");
  std::cout << std::setprecision(6) << "f = (" << r.camera.fx << ", " << r.camera.fy << ") px, c = (" << r.camera.cx
            << ", " << r.camera.cy << ") px, kappa = " << r.camera.kappa_px2() << " px^-2, rms " << r.rms_px
            << " px over " << views.size() << " view(s)\n";
}

struct HandEyeArgs {
  std::string camera, plate, gripper, image, out, json_out, debug_image, method = "joint";
  bool single_image = false;
  double corner_sigma = 0.0;
  double gamma = 1.0;
};

cv::Mat debug_image(const cv::Mat& grey, const calib::HandEyeResult& r, const calib::HandEyeEstimate& e) {
  cv::Mat img;
  cv::cvtColor(grey, img, cv::COLOR_GRAY2BGR);
  for (const auto& p : r.plate.points) cv::circle(img, cv::Point2d(p.px.x(), p.px.y()), 4, {0, 200, 0}, 1, cv::LINE_AA);
  for (const auto& c : r.corners) {
    if (!c.visible) continue;
    const cv::Point2d p(c.px.x(), c.px.y());
    cv::drawMarker(img, p, {0, 0, 255}, cv::MARKER_CROSS, 12, 1, cv::LINE_AA);
    cv::putText(img, c.name, p + cv::Point2d(6, -6), cv::FONT_HERSHEY_PLAIN, 0.8, {0, 0, 255}, 1, cv::LINE_AA);
  }
  for (const auto& g : e.gripper_points)
    if (const auto p = project(e.camera, e.cam_from_gripper * g.in_gripper))
      cv::circle(img, cv::Point2d(p->x(), p->y()), 6, {255, 100, 0}, 1, cv::LINE_AA);
  const double L = 0.01;
  const auto o = project(e.camera, e.cam_from_gripper * Eigen::Vector3d::Zero());
  const cv::Scalar colours[3] = {{0, 0, 255}, {0, 255, 0}, {255, 0, 0}};
  for (int k = 0; k < 3 && o; ++k)
    if (const auto p = project(e.camera, e.cam_from_gripper * (L * Eigen::Vector3d::Unit(k))))
      cv::line(img, cv::Point2d(o->x(), o->y()), cv::Point2d(p->x(), p->y()), colours[k], 2, cv::LINE_AA);
  return img;
}

void run_calibrate_hand_eye(const HandEyeArgs& a) {
  const CameraFile cf = load_camera_file(a.camera);
  const GripperFile gf = load_gripper_file(a.gripper);
  const detect::PlatePattern pattern = detect::PlatePattern::parse(a.plate);
  const cv::Mat grey = read_grey(a.image);
  calib::HandEyeOptions opt;
  opt.single_image = a.single_image;
  opt.corner_sigma_px = a.corner_sigma;
  opt.corners.gamma = a.gamma;
  if (cf.covariance) opt.camera_covariance = *cf.covariance;
  const calib::HandEyeResult r = calib::calibrate_hand_eye(grey, cf.camera, pattern, gf, opt);
  const calib::HandEyeEstimate& e = a.method == "joint" ? r.joint : r.sequential;
  const HandEyeFile hf = calib::to_hand_eye_file(e, a.image, a.method, true);

  json j = {{"image", a.image},
            {"camera_file", a.camera},
            {"gripper_file", a.gripper},
            {"method", a.method},
            {"single_image", a.single_image},
            {"inferred_gripper_points", r.inferred_points},
            {"plate_points", r.plate.points.size()},
            {"disc_sigma_px", r.disc_sigma_px},
            {"corner_noise", a.corner_sigma > 0.0 ? json{{"sigma_px", a.corner_sigma}}
                                                  : json{{"cov_scale", opt.corner_cov_scale},
                                                         {"bias_px", opt.corner_bias_px}}},
            {"cam_from_gripper", matrix_json(e.cam_from_gripper)},
            {"gripper_points", points_json(e.gripper_points)},
            {"tcp_covariance_m2", cov_json(e.tcp_covariance_m2)},
            {"sequential", estimate_json(r.sequential, a.single_image)},
            {"joint", estimate_json(r.joint, a.single_image)}};
  json corners = json::object();
  for (const auto& c : r.corners) {
    json o = {{"px", {c.px.x(), c.px.y()}}, {"visible", c.visible}};
    if (!c.visible) o["reason"] = c.reason;
    corners[c.name] = o;
  }
  j["corners"] = corners;
  json res = json::object();
  for (size_t i = 0; i < r.corner_names.size(); ++i)
    res[r.corner_names[i]] = {r.corner_residuals_px[i].x(), r.corner_residuals_px[i].y()};
  j["joint"]["corner_residuals_px"] = res;
  json dres = json::array();
  for (const auto& d : r.disc_residuals_px) dres.push_back({d.x(), d.y()});
  j["joint"]["disc_residuals_px"] = dres;

  const std::string png = a.debug_image.empty() ? std::string() : cli::png_bytes(debug_image(grey, r, e));
  save_hand_eye_file(a.out, hf);
  if (!a.json_out.empty()) write_file_atomic(a.json_out, j.dump(2) + "\n");
  if (!png.empty()) write_file_atomic(a.debug_image, png);
  const Eigen::Vector3d t = e.cam_from_gripper.translation() * 1e3;
  const Eigen::Vector3d sd = e.tcp_covariance_m2.diagonal().cwiseMax(0.0).cwiseSqrt() * 1e3;
  std::cout << std::fixed << std::setprecision(4) << a.method << ": TCP in camera (" << t.x() << ", " << t.y() << ", "
            << t.z() << ") mm, std (" << sd.x() << ", " << sd.y() << ", " << sd.z() << ") mm, rms " << e.rms_px
            << " px, " << r.corner_names.size() << " corners, " << r.plate.points.size() << " discs\n";
}

}  // namespace

SELFVIEW_CLI_COMMAND(export_config) {
  struct Args {
    std::string scenario, out;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "export-config",
      "Write camera.yaml, gripper.yaml and hand_eye.yaml of a scenario's simulated camera (ground truth)");
  c->add_option("scenario", a->scenario, "scenario YAML file")->required()->check(CLI::ExistingFile);
  c->add_option("--out", a->out, "output directory (created)")->required();
  c->callback([a] {
    const selfview::Scenario s = selfview::load_scenario(a->scenario);
    const auto out = selfview::export_scenario_config(s, a->out);
    std::cout << out.camera << "\n" << out.gripper << "\n" << out.hand_eye << "\n";
  });
}

SELFVIEW_CLI_COMMAND(calibrate_camera) {
  auto a = std::make_shared<CameraArgs>();
  CLI::App* c = app.add_subcommand(
      "calibrate-camera",
      "Calibrate f, kappa (and with several views the principal point and fy) from plate images");
  c->add_option("--pattern", a->pattern, "circles:COLSxROWS:PITCH[:DIAMETER] or chessboard:COLSxROWS:SQUARE (metres)")
      ->required();
  c->add_option("images", a->images, "plate images (one: the paper's model, principal point and aspect fixed)");
  c->add_option("--bag", a->bag, "read the plate images from this rosbag instead (the catkin build's selfview)")
      ->check(CLI::ExistingFile);
  c->add_option("--topic", a->topic, "with --bag: the image topic (sensor_msgs/Image or CompressedImage)");
  c->add_option("--every", a->every,
                 "with --bag: every N-th image of the topic, from the first (those without the plate are skipped)")
      ->check(CLI::PositiveNumber);
  c->add_option("--out", a->out, "camera.yaml to write (atomically)")->required();
  c->add_option("--json", a->json_out, "also write the result as JSON");
  c->add_flag("--fix-principal-point", a->fix_pp, "hold the principal point at the image centre");
  c->add_flag("--fix-aspect", a->fix_aspect, "hold fy = fx");
  c->add_option("--huber", a->huber, "Huber loss scale in pixels (0: plain least squares)")->check(CLI::NonNegativeNumber);
  c->callback([a] { run_calibrate_camera(*a); });
}

SELFVIEW_CLI_COMMAND(calibrate_hand_eye) {
  auto a = std::make_shared<HandEyeArgs>();
  CLI::App* c = app.add_subcommand(
      "calibrate-hand-eye", "cam_from_gripper from one image of the fingertips pressed on the plate (PCC)");
  c->add_option("--camera", a->camera, "camera.yaml")->required();
  c->add_option("--plate", a->plate, "plate spec, as calibrate-camera's --pattern")->required();
  c->add_option("--gripper", a->gripper, "gripper.yaml")->required();
  c->add_option("image", a->image, "the PCC image")->required();
  c->add_option("--out", a->out, "hand_eye.yaml to write (atomically)")->required();
  c->add_option("--json", a->json_out, "also write both solves, residuals and covariances as JSON");
  c->add_option("--debug-image", a->debug_image, "write an annotated PNG of the detections");
  c->add_option("--method", a->method, "which solve to save: joint (default) or sequential (the paper's)")
      ->check(CLI::IsMember({"joint", "sequential"}));
  c->add_flag("--single-image", a->single_image,
              "estimate f and kappa from this image too (the paper's off-line mode); principal point and aspect held");
  c->add_option("--corner-sigma-px", a->corner_sigma,
                "one fingertip corner noise per coordinate, pixels, for every corner (default: each corner's own "
                "covariance from the extractor, scaled as measured; see kPccCornerCovScale)")
      ->check(CLI::PositiveNumber);
  c->add_option("--gamma", a->gamma,
                "the camera's encoding gamma (pixel = 255 (linear / 255)^(1 / gamma)); 1: linear (default)")
      ->check(CLI::PositiveNumber);
  c->callback([a] { run_calibrate_hand_eye(*a); });
}
