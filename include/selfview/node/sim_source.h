// The node's simulated camera (ROS-free): the self-viewing renderer driven by
// a scripted disturbance timeline from YAML, e.g. a cable pull at t = 3 s and
// a loosened mount at t = 8 s, and blackouts in which the camera gives no
// frames. File format: config/README.md ("Simulation timeline").
//
// Each disturbance turns the camera body by `angle_rad` about `axis_in_cam`
// through `pivot_in_cam_m` (the camera frame at that moment), linearly over
// `ramp_s` (0: a step); disturbances compose in time order, so the true
// cam_from_gripper at time t is  D_k(t) ... D_1(t) * mount.cam_from_gripper.
//
// Rendering costs ~16 ms per 768x576 frame; between disturbances the scene
// is static, so the radiance image of a pose is cached and each frame is only
// re-exposed with fresh sensor noise (the same image the renderer would give
// for that seed: exact, not an approximation). Frames during a ramp are
// rendered in full.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "selfview/scenario.h"
#include "selfview/sim/self_viewing.h"

namespace selfview::node {

enum class SimEventType { kDisturb, kBlackout };

struct SimEvent {
  std::string name;
  SimEventType type = SimEventType::kDisturb;
  double t_s = 0.0;       ///< start, seconds after the simulation starts
  // kDisturb
  Eigen::Vector3d axis_in_cam = Eigen::Vector3d::UnitY();  ///< unit
  Eigen::Vector3d pivot_in_cam_m = Eigen::Vector3d::Zero();
  double angle_rad = 0.0;
  double ramp_s = 0.0;    ///< 0: a step
  // kBlackout
  double duration_s = 0.0;
};

struct SimTimeline {
  std::string file;
  std::vector<SimEvent> events;  ///< sorted by t_s
  /// Simulation length, seconds (<= 0: forever). The source stops (like a
  /// blackout without end) after it unless `loop`.
  double duration_s = 0.0;

  /// The camera motion at time t (composition of the disturbances so far).
  Eigen::Isometry3d cam_new_from_cam(double t_s) const;
  /// True while a blackout (or the end of the timeline) gives no frames.
  bool dark(double t_s) const;
  /// True while some disturbance is ramping (the pose changes from frame to frame).
  bool ramping(double t_s) const;
};

/// Reads a timeline; throws FileError naming the file and key (e.g.
/// "timeline.yaml: events[1].axis_in_cam: must be 3 numbers").
SimTimeline load_sim_timeline(const std::string& path);
/// The same from YAML text (`name` stands for the file in messages).
SimTimeline parse_sim_timeline(const std::string& yaml_text, const std::string& name);

struct SimSourceOptions {
  /// Renderer supersampling (a Fibonacci number; the scenario renderer's default is 34).
  int supersamples = 34;
  /// Cache the radiance of static poses (see above).
  bool cache = true;
  std::uint64_t seed = 1;  ///< the first frame's noise seed; frame k uses seed + k
};

struct SimFrame {
  cv::Mat grey;                                                       ///< CV_8UC1
  Eigen::Isometry3d cam_from_gripper = Eigen::Isometry3d::Identity(); ///< the truth
  bool rendered = false;  ///< rendered in full (false: re-exposed from the cache)
};

class SimSource {
 public:
  SimSource(const Scenario& scenario, SimTimeline timeline, SimSourceOptions options = {});

  /// The frame at simulation time t (frame number `k` picks the noise), or
  /// nothing while the timeline is dark.
  std::optional<SimFrame> frame(double t_s, std::uint64_t k);
  /// The off-line situation at time t: the gripper parked with its fingertips
  /// flat on the disc plate (the PCC image), the camera disturbed as at t.
  SimFrame pcc_frame(double t_s, std::uint64_t k) const;
  /// The true cam_from_gripper at time t.
  Eigen::Isometry3d truth(double t_s) const;

  const SimTimeline& timeline() const { return timeline_; }
  const Scenario& scenario() const { return sim_.scenario(); }
  int renders() const { return renders_; }
  /// Radiance values held: one image's (width x height) once a frame was cached, else 0.
  size_t cached_values() const { return cache_.size(); }

 private:
  sim::SelfViewSimulator sim_;
  SimTimeline timeline_;
  SimSourceOptions opt_;
  // The radiance image of the current static pose and its timeline segment. Only that
  // one is kept: each is width x height floats (1.8 MB at 768x576), and a long run passes
  // through many segments.
  int cache_segment_ = -1;
  std::vector<float> cache_;
  int renders_ = 0;
};

}  // namespace selfview::node
