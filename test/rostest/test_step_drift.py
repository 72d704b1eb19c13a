#!/usr/bin/env python3
"""Step drift (test/rostest/step_drift_timeline.yaml): a sudden 2 deg slip and a sudden 1.5 deg slip back
about another axis. Within 1 s of each step the tf gripper -> camera_optical_frame is back within 0.05 mm and
0.02 deg of the truth (the camera_optical_frame_truth tf of the same stamp) and stays there until the next
step. Outside the 0.5 s after each step every frame the camera gives gets its tf (>= 97 % of the frames,
~min_tf_fraction), and the node sends >= 20 tf/s (~min_tf_rate, a floor for busy machines: the simulated camera
renders on the node's own thread, so the rate is partly the machine's, while the share is the node's)."""
import sys
import threading
import time
import unittest

import os

import numpy as np
import rospkg
import rospy
import rostest
import yaml
from tf2_msgs.msg import TFMessage

# The demo evaluator's conversions (a TransformStamped to a 4x4 matrix, a rotation's angle).
sys.path.insert(0, os.path.join(rospkg.RosPack().get_path("selfview"), "scripts"))
from demo_evaluator import angle_deg, mat  # noqa: E402

END_S = 13.0  # seconds of the timeline checked
TOL_MM, TOL_DEG = 0.05, 0.02
BACK_WITHIN_S, TRANSIENT_S = 1.0, 0.5


class StepDrift(unittest.TestCase):
    def test_step_drift(self):
        rospy.init_node("test_step_drift")
        min_rate = float(rospy.get_param("~min_tf_rate", 20.0))
        min_fraction = float(rospy.get_param("~min_tf_fraction", 0.97))
        est, tru, lock = {}, {}, threading.Lock()

        def on_tf(m):
            with lock:
                for t in m.transforms:
                    if t.header.frame_id != "gripper":
                        continue
                    if t.child_frame_id == "camera_optical_frame":
                        est[t.header.stamp.to_nsec()] = mat(t)
                    elif t.child_frame_id == "camera_optical_frame_truth":
                        tru[t.header.stamp.to_nsec()] = mat(t)

        rospy.Subscriber("/tf", TFMessage, on_tf, queue_size=2000)
        end = time.time() + 40.0
        while not rospy.has_param("/selfview/sim/start_time") and time.time() < end:
            time.sleep(0.05)
        t0 = rospy.get_param("/selfview/sim/start_time")
        events = [e["t_s"] for e in yaml.safe_load(open(rospy.get_param("/selfview/sim/timeline")))["events"]]
        while rospy.Time.now().to_sec() < t0 + END_S + 0.5 and not rospy.is_shutdown():
            time.sleep(0.1)
        with lock:
            est_s = {k: v for k, v in est.items()}
            tru_s = {k: v for k, v in tru.items()}
        rel = lambda ns: ns * 1e-9 - t0
        errors = []  # (t, mm, deg) of every tf in a checked window
        for ns, E in sorted(est_s.items()):
            T = tru_s.get(ns)
            self.assertIsNotNone(T, "no truth at the stamp of a tf (%.3f s)" % rel(ns))
            D = np.linalg.inv(T) @ E
            errors.append((rel(ns), 1e3 * np.linalg.norm(D[:3, 3]), angle_deg(D[:3, :3])))
        bounds = [0.0] + events + [END_S]
        for a, b in zip(bounds[:-1], bounds[1:]):
            # The tf is back within the tolerance 1 s after the change and stays there until the next.
            window = [e for e in errors if a + BACK_WITHIN_S <= e[0] < b]
            self.assertGreater(len(window), 0, "no tf in [%.1f, %.1f) s" % (a + BACK_WITHIN_S, b))
            worst_mm = max(e[1] for e in window)
            worst_deg = max(e[2] for e in window)
            print("[step_drift] [%.1f, %.1f) s: %d tf, worst %.4f mm %.4f deg" %
                  (a + BACK_WITHIN_S, b, len(window), worst_mm, worst_deg))
            self.assertLess(worst_mm, TOL_MM, "[%.1f, %.1f) s" % (a + BACK_WITHIN_S, b))
            self.assertLess(worst_deg, TOL_DEG, "[%.1f, %.1f) s" % (a + BACK_WITHIN_S, b))
            # Outside the transient after the change (and the start-up second): the share of the camera's
            # frames (a truth tf each) that got a tf, and the rate.
            lo = a + (BACK_WITHIN_S if a == 0.0 else TRANSIENT_S)
            n = sum(1 for e in errors if lo <= e[0] < b)
            frames = sum(1 for ns in tru_s if lo <= rel(ns) < b)
            rate = n / (b - lo)
            print("[step_drift] [%.1f, %.1f) s: %d tf of %d frames, %.1f tf/s" % (lo, b, n, frames, rate))
            self.assertGreaterEqual(n, min_fraction * frames, "frames without a tf in [%.1f, %.1f) s" % (lo, b))
            self.assertGreaterEqual(rate, min_rate, "tf rate in [%.1f, %.1f) s" % (lo, b))


if __name__ == "__main__":
    rostest.rosrun("selfview", "node_step_drift", StepDrift, sys.argv)
