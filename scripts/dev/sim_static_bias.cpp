// The node's simulated camera (node::SimSource, radiance cache as in the node)
// and the on-line calibrator without ROS, on one static pose of a timeline:
// per-corner mean offset of the extracted corners from the true projection,
// the mean (bias) and standard deviation of the single-frame camera motion
// error, and the filtered estimate's error after N frames at 30 Hz.
//
// Build against the catkin workspace (scripts/lib.sh build_catkin) and run:
//   L=build/ws/devel/lib; g++ -O2 -std=c++17 scripts/dev/sim_static_bias.cpp -Iinclude -I/usr/include/eigen3 \
//     -I/usr/include/opencv4 -L$L -Wl,-rpath,$PWD/$L -lselfview_node_parts -lselfview_sim -lselfview_online -lselfview_calib \
//     -lselfview_detect -lselfview_core -lopencv_core -lyaml-cpp -o build/sim_static_bias
//   build/sim_static_bias config/scenarios/paper.yaml test/rostest/rostest_timeline.yaml T_S FRAMES [SUPERSAMPLES [SIDE_LINES [FLOOR_PX]]]
// SUPERSAMPLES 0: the node's default; SIDE_LINES 0 turns OnlineOptions::use_side_lines off (default
// on); FLOOR_PX sets OnlineOptions::side_line_floor_px.
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include "selfview/camera.h"
#include "selfview/lie.h"
#include "selfview/node/sim_source.h"
#include "selfview/online/calibrator.h"
#include "selfview/scenario.h"

using namespace selfview;

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s SCENARIO TIMELINE T_S FRAMES [SUPERSAMPLES]\n", argv[0]);
    return 2;
  }
  const Scenario sc = load_scenario(argv[1]);
  const node::SimTimeline tl = node::load_sim_timeline(argv[2]);
  const double t = std::atof(argv[3]);
  const int n = std::atoi(argv[4]);
  node::SimSourceOptions so;
  if (argc > 5 && std::atoi(argv[5]) > 0) so.supersamples = std::atoi(argv[5]);
  node::SimSource sim(sc, tl, so);
  // The pose at t as the node reaches it: the estimate starts from the truth
  // (the node has settled on it); single frames unfiltered, and a filtered run.
  const Eigen::Isometry3d truth = sim.truth(t);
  online::OnlineOptions single;
  online::OnlineOptions filtered;
  filtered.filter = true;
  if (argc > 6) single.use_side_lines = filtered.use_side_lines = std::atoi(argv[6]) != 0;
  if (argc > 7) single.side_line_floor_px = filtered.side_line_floor_px = std::atof(argv[7]);
  online::OnlineCalibrator one(sc.camera, sc.gripper_points, sc.fingers, truth, single);
  online::OnlineCalibrator avg(sc.camera, sc.gripper_points, sc.fingers, truth, filtered);
  std::map<std::string, Eigen::Vector2d> sum;
  std::map<std::string, int> cnt;
  Vector6d mean = Vector6d::Zero(), sq = Vector6d::Zero();
  int m = 0, lines = 0;
  Eigen::Isometry3d last = truth;
  for (int k = 0; k < n; ++k) {
    const auto f = sim.frame(t, std::uint64_t(k));
    if (!f) {
      std::fprintf(stderr, "the camera is dark at t = %g s\n", t);
      return 1;
    }
    one.reset();
    const auto r = one.process(f->grey, k / 30.0);
    const auto ra = avg.process(f->grey, k / 30.0);
    if (ra.measured) last = ra.cam_from_gripper;
    for (size_t i = 0; i < r.corners.size(); ++i) {
      const auto& c = r.corners[i];
      const auto p = project(sc.camera, f->cam_from_gripper * sc.gripper_points[i].in_gripper);
      if (!c.visible || !p) continue;
      if (!cnt.count(c.name)) cnt[c.name] = 0, sum[c.name].setZero();
      sum[c.name] += c.px - *p;
      ++cnt[c.name];
    }
    if (!r.measured) continue;
    lines += r.side_lines_used;
    const Vector6d e = motion_log(r.cam_from_gripper * f->cam_from_gripper.inverse());
    mean += e;
    sq += e.cwiseProduct(e);
    ++m;
  }
  for (const auto& [name, s] : sum)
    std::printf("%-18s %4d frames, mean offset from the truth [% .4f % .4f] px\n", name.c_str(), cnt[name],
                s.x() / cnt[name], s.y() / cnt[name]);
  if (m == 0) return 1;
  mean /= m;
  const Vector6d sd = (sq / m - mean.cwiseProduct(mean)).cwiseMax(0.0).cwiseSqrt();
  const double r2d = 180.0 / M_PI;
  std::printf("side lines used per frame: %.2f\n", double(lines) / m);
  std::printf("single frames (%d): camera rotation error mean [% .5f % .5f % .5f] deg (|mean| %.5f), std [%.5f %.5f %.5f] deg\n",
              m, mean[0] * r2d, mean[1] * r2d, mean[2] * r2d, mean.head<3>().norm() * r2d, sd[0] * r2d, sd[1] * r2d,
              sd[2] * r2d);
  // As the rostest: D = (true gripper_from_cam)^-1 * estimated gripper_from_cam.
  const Eigen::Isometry3d D = truth * last.inverse();
  std::printf("filtered after %d frames: %.4f mm %.5f deg (gripper_from_cam against the truth)\n", n,
              D.translation().norm() * 1e3, rotation_angle(D.linear()) * r2d);
  return 0;
}
