// The paper's three situations as rendered images with exact ground truth:
//  (a) the off-line PCC image: fingertips pressed flat on the disc plate
//      (contact plane = plate plane, plate centre inside the fingertips' hull);
//  (b) plate-only views at varied poses, for camera calibration;
//  (c) on-line frames: the gripper above a table with an object between the
//      fingers, the camera disturbed as a scenario case says.
// Everything is placed from a Scenario; images go through the real camera
// model (renderer.h) and the imaging effects (imaging.h).
#pragma once

#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "selfview/scenario.h"
#include "selfview/sim/renderer.h"

namespace selfview::sim {

enum class ShotKind { kPcc, kPlate, kOnline };
const char* to_string(ShotKind k);

struct CornerTruth {
  std::string name;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  ///< distorted pixel of the corner
  bool visible = false;                           ///< in the image and not occluded
};

struct DiscTruth {
  int col = 0, row = 0;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  ///< projected centre of the disc (not its ellipse's)
  bool visible = false;                           ///< centre and whole rim in the image, unoccluded (16 rim points)
  /// Visible, and so is the rim's blurred step: 64 points round the rim and
  /// 64 more beyond it by two blur sigmas and half a pixel (PSF, pixel and
  /// motion together) are in the image and unoccluded. A disc that is
  /// visible but not whole (its rim within its blur of the image border or
  /// of a finger) may be measured or left out: the recall counts only the
  /// whole discs, an invented detection is one of a disc not visible.
  bool whole = false;
};

struct Disturbance {
  std::string case_name;
  double angle_rad = 0.0;
  Eigen::Vector3d axis_in_cam = Eigen::Vector3d::UnitY();
  Eigen::Isometry3d cam_new_from_cam = Eigen::Isometry3d::Identity();
};

/// A shot: what is in front of the camera and where.
struct Shot {
  ShotKind kind = ShotKind::kPcc;
  bool has_gripper = true;
  bool has_plate = true;
  Eigen::Isometry3d cam_from_gripper = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d cam_from_plate = Eigen::Isometry3d::Identity();
  std::optional<Disturbance> disturbance;
  std::uint64_t seed = 1;  ///< of the imaging noise
};

struct FrameTruth {
  Shot shot;
  std::vector<CornerTruth> corners;  ///< scenario order (inner corners first); empty without gripper
  std::vector<DiscTruth> discs;      ///< row-major (row * cols + col); empty without plate
};

struct Frame {
  cv::Mat image;  ///< CV_8UC1
  FrameTruth truth;
};

class SelfViewSimulator {
 public:
  /// The renderer applies the scenario's optical blur (options.psf_sigma_px
  /// is set from scenario.imaging); exposure() is what is left for expose().
  explicit SelfViewSimulator(const Scenario& scenario, RenderOptions options = {});

  const Scenario& scenario() const { return scenario_; }
  const Renderer& renderer() const { return renderer_; }
  /// The scenario's imaging effects without the PSF, which renderer() has
  /// already applied: expose(camera, radiance, exposure(), seed).
  const Imaging& exposure() const { return exposure_; }

  /// (a) The PCC shot: the fingertips pressed on the plate with the TCP
  /// `tcp_offset_m` from the plate centre and the gripper turned by `angle`
  /// about its z in the plate; camera = the mount, optionally disturbed.
  Shot pcc_shot(double angle_rad, const Eigen::Vector2d& tcp_offset_m, std::uint64_t seed,
                const std::optional<Disturbance>& disturbance = std::nullopt) const;
  /// A random PCC shot (angle within +-15 deg, offset within +-3 mm).
  Shot random_pcc_shot(std::mt19937_64& rng, const std::optional<Disturbance>& disturbance = std::nullopt) const;
  /// (b) The plate alone seen from `cam_from_plate`.
  Shot plate_shot(const Eigen::Isometry3d& cam_from_plate, std::uint64_t seed) const;
  /// A random calibration view: 0.11-0.17 m from the plate centre, tilted up to 35 deg.
  Shot random_plate_shot(std::mt19937_64& rng) const;
  /// (c) The on-line frame: gripper in the air above the table.
  Shot online_shot(std::uint64_t seed, const std::optional<Disturbance>& disturbance = std::nullopt) const;

  /// A disturbance of scenario case `case_index` scaled by `fraction` of a
  /// size drawn as the evaluation draws it (size, spread, axis jitter).
  Disturbance draw_disturbance(size_t case_index, std::mt19937_64& rng, double fraction = 1.0) const;

  Scene scene(const Shot& shot) const;
  FrameTruth truth(const Shot& shot) const;
  /// Renders the radiance, exposes it and fills the ground truth;
  /// `expected_grey` as expose()'s.
  Frame render(const Shot& shot, RenderStats* stats = nullptr, cv::Mat* expected_grey = nullptr) const;

  /// The plate's centre in its own frame (the disc grid's centre).
  Eigen::Vector3d plate_centre() const;

 private:
  /// In front of the camera and not occluded, for each point (camera frame).
  std::vector<bool> visible(const Scene& scene, const std::vector<Eigen::Vector3d>& points_in_cam) const;

  Scenario scenario_;
  Renderer renderer_;
  Imaging exposure_;
  std::shared_ptr<const Texture> table_texture_;
};

/// The ground-truth JSON of `selfview render`: image, cam_from_gripper and
/// cam_from_plate (4x4 row-major, metres), corners {name: {px, visible}},
/// discs [[u, v, visible], ...] and what was rendered.
nlohmann::json to_json(const FrameTruth& truth, const std::string& image_file);

/// 4x4 row-major list of lists.
nlohmann::json matrix_json(const Eigen::Isometry3d& T);

}  // namespace selfview::sim
