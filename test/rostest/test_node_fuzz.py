#!/usr/bin/env python3
"""Topic fuzz: the node on the topic source gets bad stamps (0, duplicate, backward, future), wrong sizes
(384x288, 1536x1152), other encodings (rgb8, 16UC1, bayer_rggb8, an unknown one), a step that is not the
width (padded, and too short) and truncated data, between good frames. It must stay up, send no tf with a
zero or repeated stamp nor for any refused frame, never publish a measured pose with a zero covariance, set
diagnostics to ERROR while it is given only bad frames and reach lost by the wall clock, then recover."""
import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from sensor_msgs.msg import Image
from tf2_msgs.msg import TFMessage

from selfview_rostest_util import exported_scenario, image_msg, start_topic_node

NAME = "selfview_fuzz"
LOST_AFTER_S = 2.0


class Fuzz(unittest.TestCase):
    def test_fuzz(self):
        rospy.init_node("test_node_fuzz")
        d, grey, _ = exported_scenario("selfview_fuzz_")
        h, w = grey.shape
        rng = np.random.default_rng(20261215)
        tfs, poses, diag, lock = [], [], [], threading.Lock()

        def on_tf(m):
            with lock:
                tfs.extend(t.header.stamp.to_nsec() for t in m.transforms if t.child_frame_id == "camera_optical_frame")

        def on_pose(m):
            with lock:
                poses.append(m)

        def on_diag(m):
            with lock:
                for s in m.status:
                    if NAME in s.name:
                        diag.append((time.time(), s.level, {kv.key: kv.value for kv in s.values}, s.message))

        rospy.Subscriber("/tf", TFMessage, on_tf, queue_size=1000)
        rospy.Subscriber("/" + NAME + "/pose", PoseWithCovarianceStamped, on_pose, queue_size=100)
        rospy.Subscriber("/diagnostics", DiagnosticArray, on_diag, queue_size=100)
        pub = rospy.Publisher("/" + NAME + "_images", Image, queue_size=50)
        node = start_topic_node(NAME, d, lost_after_s=LOST_AFTER_S, stale_after_s=0.5, diagnostic_interval_s=0.2)
        try:
            while pub.get_num_connections() == 0 and node.poll() is None:
                time.sleep(0.05)
            refused = set()  # stamps of frames that must get no tf
            last_good = [None]

            def good():
                m = image_msg(grey, rospy.Time.now())
                last_good[0] = m.header.stamp
                pub.publish(m)
                time.sleep(0.1)

            def bad(m, stamp=None):
                if stamp is None:
                    stamp = rospy.Time.now()
                    refused.add(stamp.to_nsec())
                m.header.stamp = stamp
                pub.publish(m)
                time.sleep(0.1)

            def at(stamp):  # a good image at a stamp that must be refused
                refused.add(stamp.to_nsec())
                bad(image_msg(grey, stamp), stamp)

            def raw(width, height, encoding, step, data):
                m = Image(height=height, width=width, encoding=encoding, step=step, data=data)
                m.header.frame_id = "camera_optical_frame"
                return m

            noise = lambda shape: rng.integers(0, 256, size=shape, dtype=np.uint8)
            cases = [
                ("stamp 0", lambda: bad(image_msg(grey, rospy.Time(0)), rospy.Time(0))),
                ("duplicate stamp", lambda: bad(image_msg(grey, last_good[0]), last_good[0])),
                ("backward stamp", lambda: at(last_good[0] - rospy.Duration(1.0))),
                ("future stamp", lambda: at(rospy.Time.now() + rospy.Duration(10.0))),
                ("384x288", lambda: bad(image_msg(noise((288, 384)), rospy.Time(0)))),
                ("1536x1152", lambda: bad(image_msg(noise((1152, 1536)), rospy.Time(0)))),
                ("16UC1", lambda: bad(raw(w, h, "16UC1", 2 * w, noise((h, 2 * w)).tobytes()))),
                ("unknown encoding", lambda: bad(raw(w, h, "no_such_encoding", w, grey.tobytes()))),
                ("step shorter than the width", lambda: bad(raw(w, h, "mono8", w - 1, grey.tobytes()[: (w - 1) * h]))),
                ("truncated data", lambda: bad(raw(w, h, "mono8", w, grey.tobytes()[: w * h // 2]))),
                ("empty", lambda: bad(raw(0, 0, "mono8", 0, b""))),
                ("rgb8 384x288", lambda: bad(image_msg(noise((288, 384, 3)), rospy.Time(0), "rgb8"))),
            ]
            # Frames that are valid images of the calibrated size in another layout: taken or refused, the
            # node stays up and the assertions on stamps and covariances hold.
            other = [
                ("rgb8", lambda: pub.publish(image_msg(np.dstack([grey] * 3), rospy.Time.now(), "rgb8"))),
                ("bayer_rggb8", lambda: pub.publish(image_msg(grey, rospy.Time.now(), "bayer_rggb8"))),
                ("padded step", lambda: pub.publish(_padded(grey, rospy.Time.now()))),
            ]
            # --- good frames, then each case between good frames ---------------------------------
            for _ in range(20):
                good()
            for _, c in cases + other:
                c()
                time.sleep(0.1)
                good()
            for _ in range(10):
                good()
            self.assertIsNone(node.poll(), "the node died")
            with lock:
                n_good_phase = len(tfs)
            self.assertGreater(n_good_phase, 20, "tf from the good frames")
            # --- only bad frames: ERROR at once, lost by the wall clock ----------------------------
            t_bad = time.time()
            k = 0
            while time.time() - t_bad < LOST_AFTER_S + 1.5:
                cases[k % len(cases)][1]()
                k += 1
            with lock:
                during = [x for x in diag if x[0] > t_bad + 0.6]
                n_bad_phase = len(tfs) - n_good_phase
            self.assertTrue(during, "no diagnostics during the bad frames")
            self.assertTrue(all(x[1] == 2 for x in during), "diagnostics while only bad frames come: %s" %
                            sorted(set((x[1], x[3]) for x in during)))
            late = [x for x in during if x[0] > t_bad + LOST_AFTER_S + 0.5]
            self.assertTrue(late and all(x[2].get("health") == "lost" for x in late),
                            "health by the wall clock after %.1f s of bad frames: %s" %
                            (LOST_AFTER_S, sorted(set(x[2].get("health") for x in late))))
            self.assertEqual(n_bad_phase, 0, "tf sent while only bad frames came")
            # --- good frames again: back -----------------------------------------------------------
            t_back = time.time()
            for _ in range(20):
                good()
            t_back_end = time.time()
            time.sleep(0.5)
            self.assertIsNone(node.poll(), "the node died")
            with lock:
                stamps = list(tfs)
                ps = list(poses)
                n_back = len(tfs) - n_good_phase
                back = [x for x in diag if t_back + 1.0 < x[0] < t_back_end]
            self.assertGreater(n_back, 10, "tf after good frames came back")
            self.assertTrue(back and all(x[1] < 2 for x in back), "diagnostics after good frames came back: %s" %
                            sorted(set((x[1], x[3]) for x in back)))
            self.assertNotIn(0, stamps, "a tf with a zero stamp")
            self.assertEqual(len(stamps), len(set(stamps)), "a tf stamp repeated")
            self.assertFalse(refused & set(stamps), "a tf for a refused frame")
            self.assertTrue(ps, "no ~pose")
            for p in ps:
                self.assertTrue(any(abs(c) > 0 for c in p.pose.covariance), "a measured pose with a zero covariance")
                self.assertNotEqual(p.header.stamp.to_nsec(), 0)
            print("[fuzz] %d bad cases, %d layouts, %d frames in the bad phase; tf %d, pose %d" %
                  (len(cases), len(other), k, len(stamps), len(ps)))
        finally:
            alive = node.poll() is None
            if alive:
                node.terminate()
                node.wait(timeout=10)
            else:
                print(node.stdout.read())


def _padded(grey, stamp):
    h, w = grey.shape
    padded = np.zeros((h, w + 32), np.uint8)
    padded[:, :w] = grey
    m = image_msg(padded, stamp)
    m.width = w
    return m


if __name__ == "__main__":
    rostest.rosrun("selfview", "node_fuzz", Fuzz, sys.argv)
