#include "selfview/node/sim_source.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "selfview/io.h"
#include "selfview/sim/imaging.h"

namespace selfview::node {

namespace {

// The camera motion of a body turn about an axis through a pivot: the same
// convention as the scenario's disturbance cases.
Eigen::Isometry3d turn(const SimEvent& e, double fraction) {
  return disturbance_cam_new_from_cam(e.axis_in_cam, e.pivot_in_cam_m, fraction * e.angle_rad);
}

double fraction_at(const SimEvent& e, double t) {
  if (t < e.t_s) return 0.0;
  if (e.ramp_s <= 0.0) return 1.0;
  return std::min(1.0, (t - e.t_s) / e.ramp_s);
}

struct Reader {
  std::string file;
  [[noreturn]] void bad(const std::string& key, const std::string& what) const {
    throw FileError(file + ": " + key + ": " + what);
  }
  double number(const YAML::Node& n, const std::string& key) const {
    if (!n || !n.IsScalar()) bad(key, "must be a number");
    double v = 0.0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      bad(key, "must be a number, got '" + n.Scalar() + "'");
    }
    if (!std::isfinite(v)) bad(key, "must be finite");
    return v;
  }
  std::string text(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) bad(key, "must be a string");
    return n.Scalar();
  }
  Eigen::Vector3d vec3(const YAML::Node& n, const std::string& key) const {
    if (!n || !n.IsSequence() || n.size() != 3) bad(key, "must be 3 numbers");
    return {number(n[0], key + "[0]"), number(n[1], key + "[1]"), number(n[2], key + "[2]")};
  }
};

}  // namespace

Eigen::Isometry3d SimTimeline::cam_new_from_cam(double t) const {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  for (const auto& e : events)
    if (e.type == SimEventType::kDisturb && t >= e.t_s) m = turn(e, fraction_at(e, t)) * m;
  return m;
}

bool SimTimeline::dark(double t) const {
  if (duration_s > 0.0 && t >= duration_s) return true;
  for (const auto& e : events)
    if (e.type == SimEventType::kBlackout && t >= e.t_s && t < e.t_s + e.duration_s) return true;
  return false;
}

bool SimTimeline::ramping(double t) const {
  for (const auto& e : events)
    if (e.type == SimEventType::kDisturb && e.ramp_s > 0.0 && t >= e.t_s && t < e.t_s + e.ramp_s) return true;
  return false;
}

SimTimeline parse_sim_timeline(const std::string& text, const std::string& name) {
  Reader r{name};
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw FileError(name + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap()) throw FileError(name + ": must be a YAML map with 'version' and 'events'");
  if (!root["version"]) r.bad("version", "missing (must be 1)");
  if (r.number(root["version"], "version") != 1.0) r.bad("version", "must be 1");
  SimTimeline tl;
  tl.file = name;
  if (root["duration_s"]) tl.duration_s = r.number(root["duration_s"], "duration_s");
  const YAML::Node ev = root["events"];
  if (ev && !ev.IsSequence()) r.bad("events", "must be a list");
  for (std::size_t i = 0; ev && i < ev.size(); ++i) {
    const std::string k = "events[" + std::to_string(i) + "]";
    const YAML::Node n = ev[i];
    if (!n.IsMap()) r.bad(k, "must be a map");
    SimEvent e;
    e.name = n["name"] ? r.text(n["name"], k + ".name") : k;
    if (!n["t_s"]) r.bad(k + ".t_s", "missing");
    e.t_s = r.number(n["t_s"], k + ".t_s");
    if (e.t_s < 0.0) r.bad(k + ".t_s", "must be >= 0");
    const std::string type = n["type"] ? r.text(n["type"], k + ".type") : "disturb";
    if (type == "disturb") {
      e.type = SimEventType::kDisturb;
      if (!n["axis_in_cam"]) r.bad(k + ".axis_in_cam", "missing");
      e.axis_in_cam = r.vec3(n["axis_in_cam"], k + ".axis_in_cam");
      if (e.axis_in_cam.norm() < 1e-9) r.bad(k + ".axis_in_cam", "must not be zero");
      e.axis_in_cam.normalize();
      if (n["pivot_in_cam_m"]) e.pivot_in_cam_m = r.vec3(n["pivot_in_cam_m"], k + ".pivot_in_cam_m");
      if (!n["angle_rad"]) r.bad(k + ".angle_rad", "missing");
      e.angle_rad = r.number(n["angle_rad"], k + ".angle_rad");
      if (std::abs(e.angle_rad) > 0.5) r.bad(k + ".angle_rad", "a mount disturbance above 0.5 rad is not plausible");
      if (n["ramp_s"]) e.ramp_s = r.number(n["ramp_s"], k + ".ramp_s");
      if (e.ramp_s < 0.0) r.bad(k + ".ramp_s", "must be >= 0");
    } else if (type == "blackout") {
      e.type = SimEventType::kBlackout;
      if (!n["duration_s"]) r.bad(k + ".duration_s", "missing");
      e.duration_s = r.number(n["duration_s"], k + ".duration_s");
      if (e.duration_s <= 0.0) r.bad(k + ".duration_s", "must be > 0");
    } else {
      r.bad(k + ".type", "'" + type + "' is not one of disturb, blackout");
    }
    tl.events.push_back(e);
  }
  std::stable_sort(tl.events.begin(), tl.events.end(), [](const SimEvent& a, const SimEvent& b) { return a.t_s < b.t_s; });
  return tl;
}

SimTimeline load_sim_timeline(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw FileError(path + ": cannot open the simulation timeline");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_sim_timeline(ss.str(), path);
}

SimSource::SimSource(const Scenario& scenario, SimTimeline timeline, SimSourceOptions options)
    : sim_(scenario, [&] {
        sim::RenderOptions ro;
        ro.supersamples = options.supersamples;
        return ro;
      }()),
      timeline_(std::move(timeline)),
      opt_(options) {}

Eigen::Isometry3d SimSource::truth(double t) const {
  return timeline_.cam_new_from_cam(t) * sim_.scenario().mount.cam_from_gripper();
}

SimFrame SimSource::pcc_frame(double t, std::uint64_t k) const {
  sim::Disturbance d;
  d.case_name = "timeline";
  d.cam_new_from_cam = timeline_.cam_new_from_cam(t);
  const sim::Shot shot = sim_.pcc_shot(0.0, Eigen::Vector2d::Zero(), opt_.seed + k, d);
  sim::Frame fr = sim_.render(shot);
  SimFrame f;
  f.grey = fr.image;
  f.cam_from_gripper = shot.cam_from_gripper;
  f.rendered = true;
  return f;
}

std::optional<SimFrame> SimSource::frame(double t, std::uint64_t k) {
  if (timeline_.dark(t)) return std::nullopt;
  sim::Disturbance d;
  d.case_name = "timeline";
  d.cam_new_from_cam = timeline_.cam_new_from_cam(t);
  const sim::Shot shot = sim_.online_shot(opt_.seed + k, d);
  SimFrame f;
  f.cam_from_gripper = shot.cam_from_gripper;
  const std::vector<float>* radiance = nullptr;
  std::vector<float> fresh;
  if (opt_.cache && !timeline_.ramping(t)) {
    int segment = 0;
    for (const auto& e : timeline_.events) segment += (e.type == SimEventType::kDisturb && t >= e.t_s) ? 1 : 0;
    if (segment != cache_segment_) {
      sim_.renderer().render(sim_.scene(shot), &cache_);
      cache_segment_ = segment;
      ++renders_;
      f.rendered = true;
    }
    radiance = &cache_;
  } else {
    sim_.renderer().render(sim_.scene(shot), &fresh);
    ++renders_;
    f.rendered = true;
    radiance = &fresh;
  }
  f.grey = sim::expose(sim_.scenario().camera, *radiance, sim_.exposure(), shot.seed);
  return f;
}

}  // namespace selfview::node
