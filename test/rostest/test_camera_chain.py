#!/usr/bin/env python3
"""The node beside a usb_cam-like camera (test/rostest/usb_cam_like.py: the simulator's frame and the
camera_info of an ost.yaml), in topic mode with camera_info: the tf chain base_link -> flange -> gripper
-> camera_optical_frame resolves through a tf2 buffer, before the first measured frame (the reference of
hand_eye.yaml, ~status startup) and after (the measured transform, ~status update), with and without
camera_root_frame (the driver owning camera_link -> camera_optical_frame; while that is missing nothing is
sent). A camera_info of the wrong size refuses the frames; one whose K disagrees with camera.yaml's is
warned about once, and the frames are used with the node's model."""
import os
import subprocess
import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import CameraInfo
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

from selfview.msg import Status
from selfview_rostest_util import exported_scenario, start_topic_node


def quat_of(R):
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = np.copysign(np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0, R[2, 1] - R[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0, R[0, 2] - R[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0, R[1, 0] - R[0, 1])
    return x, y, z, w


def matrix_of(t):
    q, p = t.transform.rotation, t.transform.translation
    x, y, z, w = q.x, q.y, q.z, q.w
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [p.x, p.y, p.z]
    return T


def rot(axis, a):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def tf_msg(parent, child, T):
    m = TransformStamped()
    m.header.stamp = rospy.Time.now()
    m.header.frame_id, m.child_frame_id = parent, child
    m.transform.translation.x, m.transform.translation.y, m.transform.translation.z = T[:3, 3]
    (m.transform.rotation.x, m.transform.rotation.y, m.transform.rotation.z,
     m.transform.rotation.w) = quat_of(T[:3, :3])
    return m


def make(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


# The robot: base_link -> flange (an arm pose) -> gripper (the gripper's drawing, 0.18 m along z).
BASE_FROM_FLANGE = make(rot([0.3, -1.0, 0.2], 2.1), [0.42, -0.13, 0.61])
FLANGE_FROM_GRIPPER = make(np.eye(3), [0.0, 0.0, 0.18])
# A driver's URDF: camera_link (x forward, z up) -> camera_optical_frame (z forward), 12 mm along y.
LINK_FROM_OPTICAL = make(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]), [0.0, 0.012, 0.0])


def write_ost(d, width=None, height=None, cx_offset=0.0):
    """camera_calibration's ost.yaml for camera.yaml's model: plumb_bob k1 k2 k3 fitted to the kappa model
    over the image by linear least squares (the node's comparison then finds them within 0.1 px)."""
    c = yaml.safe_load(open(os.path.join(d, "camera.yaml")))
    fx, fy, cx, cy, kdu, w, h = c["fx"], c["fy"], c["cx"], c["cy"], c["kdu"], c["width"], c["height"]
    u, v = np.meshgrid(np.linspace(-0.5, w - 0.5, 41), np.linspace(-0.5, h - 0.5, 31))
    xd = np.stack([(u.ravel() - cx) / fx, (v.ravel() - cy) / fy], 1)
    xu = xd * (1.0 + kdu * (xd ** 2).sum(1))[:, None]
    r2 = (xu ** 2).sum(1)
    keep = r2 > 0
    A = np.stack([r2, r2 ** 2, r2 ** 3], 1)[keep]
    b = (np.linalg.norm(xd, axis=1) / np.linalg.norm(xu, axis=1) - 1.0)[keep]
    k = np.linalg.lstsq(A, b, rcond=None)[0]
    cx += cx_offset
    ost = {"image_width": width or w, "image_height": height or h, "camera_name": "usb_cam",
           "camera_matrix": {"rows": 3, "cols": 3, "data": [fx, 0, cx, 0, fy, cy, 0, 0, 1]},
           "distortion_model": "plumb_bob",
           "distortion_coefficients": {"rows": 1, "cols": 5, "data": [float(k[0]), float(k[1]), 0.0, 0.0, float(k[2])]},
           "rectification_matrix": {"rows": 3, "cols": 3, "data": [1, 0, 0, 0, 1, 0, 0, 0, 1]},
           "projection_matrix": {"rows": 3, "cols": 4, "data": [fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0]}}
    p = os.path.join(d, "ost_%dx%d_%g.yaml" % (ost["image_width"], ost["image_height"], cx_offset))
    yaml.safe_dump(ost, open(p, "w"))
    return p


class CameraChain(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.d, _, cls.truth = exported_scenario("selfview_chain_")
        cls.frames = os.path.join(cls.d, "frames")
        os.makedirs(cls.frames)
        os.rename(os.path.join(cls.d, "online_0000.png"), os.path.join(cls.frames, "online_0000.png"))
        he = yaml.safe_load(open(os.path.join(cls.d, "hand_eye.yaml")))
        cls.reference = np.array(he["cam_from_gripper"], float).reshape(4, 4)
        rospy.init_node("test_camera_chain")
        cls.static = tf2_ros.StaticTransformBroadcaster()
        cls.lock = threading.Lock()
        cls.tfs, cls.status, cls.diag = [], [], []
        rospy.Subscriber("/tf", TFMessage, cls.on_tf, queue_size=200)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diag, queue_size=20)

    @classmethod
    def on_tf(cls, m):
        with cls.lock:
            cls.tfs.extend((t.header.frame_id, t.child_frame_id) for t in m.transforms)

    @classmethod
    def on_diag(cls, m):
        with cls.lock:
            cls.diag.extend(s for s in m.status if "selfview" in s.name)

    def setUp(self):
        self.procs = []

    def tearDown(self):
        for p in self.procs:
            p.terminate()
            p.wait(timeout=10)

    def start_camera(self, ost):
        script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "usb_cam_like.py")
        self.procs.append(subprocess.Popen([sys.executable, script, "__name:=usb_cam", "_camera_info_url:=file://" + ost,
                                            "_image_dir:=" + self.frames, "_framerate:=15"]))

    def wait_status(self, topic, pred, timeout):
        end = time.time() + timeout
        while time.time() < end:
            try:
                s = rospy.wait_for_message(topic, Status, timeout=1.0)
            except rospy.ROSException:
                continue
            if pred(s):
                return s
        return None

    def lookup(self, timeout=5.0):
        return matrix_of(self.buffer.lookup_transform("base_link", "camera_optical_frame", rospy.Time(0),
                                                      rospy.Duration(timeout)))

    def check_chain(self, name, root):
        base_from_gripper = BASE_FROM_FLANGE @ FLANGE_FROM_GRIPPER
        robot = [tf_msg("base_link", "flange", BASE_FROM_FLANGE), tf_msg("flange", "gripper", FLANGE_FROM_GRIPPER)]
        self.static.sendTransform(robot)
        # A consumer that starts with the node (a buffer of its own: the other case's frames are not in it).
        self.buffer = tf2_ros.Buffer(rospy.Duration(30.0))
        self.listener = tf2_ros.TransformListener(self.buffer)
        params = {"topic__image": "/usb_cam/image_raw", "topic__camera_info": True, "hold_tf_rate_hz": 10.0}
        if root:
            params["camera_root_frame"] = "camera_link"
        node = start_topic_node(name, self.d, **params)
        self.procs.append(node)
        log = []
        threading.Thread(target=lambda: log.extend(node.stdout), daemon=True).start()  # the pipe must not fill
        self.addCleanup(lambda: print("".join(log[-30:])))
        topic = "/" + name + "/status"
        with self.lock:
            del self.tfs[:]
        if root:
            # The driver's camera_link -> camera_optical_frame is not there yet: nothing is sent.
            s = self.wait_status(topic, lambda s: True, 15.0)
            self.assertIsNotNone(s, "no ~status")
            self.assertFalse(s.tf_sent, "a transform sent without camera_link -> camera_optical_frame")
            self.assertEqual(s.child_frame, "camera_link")
            rospy.sleep(0.5)
            with self.lock:
                self.assertNotIn(("gripper", "camera_link"), self.tfs, "sent without the driver's transform")
            self.static.sendTransform(robot + [tf_msg("camera_link", "camera_optical_frame", LINK_FROM_OPTICAL)])

        # Before the first frame: the reference, and a consumer's lookup succeeds.
        s = self.wait_status(topic, lambda s: s.tf_sent, 15.0)
        self.assertIsNotNone(s, "no transform sent before the first frame")
        self.assertEqual(s.state, Status.STARTUP)
        self.assertFalse(s.measured)
        T = self.lookup()
        want = base_from_gripper @ np.linalg.inv(self.reference)
        self.assertLess(np.abs(T - want).max(), 1e-6, "before the first frame: base_link -> camera is the reference")
        print("[camera_chain] %s: before the first frame, lookup base_link -> camera_optical_frame = the reference "
              "(%.2e)" % (name, np.abs(T - want).max()))

        # The camera starts: measured transforms, the chain at the frame's truth.
        self.start_camera(write_ost(self.d))
        s = self.wait_status(topic, lambda s: s.measured, 30.0)
        self.assertIsNotNone(s, "no measured transform from the camera's frames")
        self.assertIn(s.state, (Status.UPDATE, Status.RECALIBRATE))
        rospy.sleep(1.0)
        T = self.lookup()
        want = base_from_gripper @ np.linalg.inv(self.truth)
        err_mm = 1e3 * np.linalg.norm(T[:3, 3] - want[:3, 3])
        err_deg = np.degrees(np.arccos(np.clip((np.trace(T[:3, :3].T @ want[:3, :3]) - 1) / 2, -1, 1)))
        print("[camera_chain] %s: measured, base_link -> camera_optical_frame %.4f mm %.4f deg from the truth"
              % (name, err_mm, err_deg))
        self.assertLess(err_mm, 0.2)
        self.assertLess(err_deg, 0.02)
        with self.lock:
            parents = {p for (p, c) in self.tfs if c == "camera_optical_frame"}
            diag = list(self.diag[-5:])
        # One parent for camera_optical_frame: with camera_root_frame the driver's (on /tf_static), and
        # the node sends gripper -> camera_link on /tf.
        self.assertEqual(parents, set() if root else {"gripper"}, "a second parent for camera_optical_frame")
        if root:
            with self.lock:
                self.assertIn(("gripper", "camera_link"), self.tfs)
        info = [kv.value for s in diag for kv in s.values if kv.key == "camera_info"]
        self.assertTrue(info and info[-1].startswith("agrees"), "camera_info check: %s" % info)

        # A camera_info of another size: frames refused, named in the diagnostics; the held transform goes on.
        self.procs.pop().terminate()
        self.start_camera(write_ost(self.d, 640, 480))
        end, refused = time.time() + 10.0, None
        while time.time() < end and not refused:
            rospy.sleep(0.3)
            with self.lock:
                refused = [s.message for s in self.diag[-3:] if "camera_info says 640x480" in s.message]
        self.assertTrue(refused, "frames with a 640x480 camera_info not refused")
        self.assertIn("768x576", refused[-1])
        s = self.wait_status(topic, lambda s: True, 5.0)
        self.assertFalse(s.measured)
        self.assertIn(s.state, (Status.HOLD, Status.STALE, Status.LOST))
        self.assertTrue(s.tf_sent)
        self.lookup()

    def test_3_camera_info_that_disagrees_warns_once(self):
        # cx 2 px off camera.yaml's: a WARN once naming K, diagnostics "disagrees"; the frames are used.
        name = "selfview_chain_k"
        node = start_topic_node(name, self.d, topic__image="/usb_cam/image_raw", topic__camera_info=True)
        self.procs.append(node)
        log = []
        threading.Thread(target=lambda: log.extend(node.stdout), daemon=True).start()
        self.start_camera(write_ost(self.d, cx_offset=2.0))
        end, info = time.time() + 20.0, []
        while time.time() < end and not info:
            rospy.sleep(0.3)
            with self.lock:
                info = [kv.value for s in self.diag if s.name.endswith(name + ": selfview") or name in s.name
                        for kv in s.values if kv.key == "camera_info"]
        self.assertTrue(info, "no camera_info check in the diagnostics")
        self.assertTrue(info[-1].startswith("disagrees"), info[-1])
        print("[camera_chain] cx 2 px off: %s" % info[-1])
        self.assertIsNotNone(self.wait_status("/" + name + "/status", lambda s: s.measured, 20.0),
                             "the frames are used with the node's own model")
        rospy.sleep(2.0)
        warned = [l for l in log if "disagrees with camera_file" in l]
        self.assertEqual(len(warned), 1, "warned %d times" % len(warned))
        self.assertIn("cx 385.500", warned[0])

    def test_4_camera_info_url_in_place_of_camera_file(self):
        # usb_cam's camera_info_url: the node reads the ost.yaml the camera reads and fits its own model to it;
        # the camera's camera_info then agrees with the node's model, and the frames are measured.
        # The ost.yaml's cx is 1 px off camera.yaml's, so that the published K tells which model is used, and
        # the hand-eye file has no camera key of its own (which would take precedence over either).
        name = "selfview_chain_url"
        ost = write_ost(self.d, cx_offset=1.0)
        he = yaml.safe_load(open(os.path.join(self.d, "hand_eye.yaml")))
        del he["camera"]
        he_path = os.path.join(self.d, "hand_eye_without_camera.yaml")
        yaml.safe_dump(he, open(he_path, "w"))
        node = start_topic_node(name, self.d, topic__image="/usb_cam/image_raw", topic__camera_info=True,
                                camera_file="", camera_info_url="file://" + ost, hand_eye_file=he_path)
        self.procs.append(node)
        log = []
        threading.Thread(target=lambda: log.extend(node.stdout), daemon=True).start()
        self.addCleanup(lambda: print("".join(log[-30:])))
        info_msg = rospy.wait_for_message("/" + name + "/camera_info", CameraInfo, timeout=15.0)
        K = yaml.safe_load(open(ost))["camera_matrix"]["data"]
        dK = max(abs(a - b) for a, b in zip(info_msg.K, K))
        print("[camera_chain] camera_info_url: the node's K within %.4f px of the ost.yaml's" % dK)
        self.assertLess(dK, 0.05, "the node's model is not the camera_info_url's")
        self.start_camera(ost)
        self.assertIsNotNone(self.wait_status("/" + name + "/status", lambda s: s.measured, 30.0),
                             "no measured transform with the camera_info_url's model")
        end, info = time.time() + 10.0, []
        while time.time() < end and not info:
            rospy.sleep(0.3)
            with self.lock:
                info = [kv.value for s in self.diag if name in s.name for kv in s.values if kv.key == "camera_info"]
        self.assertTrue(info and info[-1].startswith("agrees with camera_info_url"), "camera_info check: %s" % info)

    def test_1_optical_frame(self):
        self.check_chain("selfview_chain", False)

    def test_2_camera_root_frame(self):
        self.check_chain("selfview_chain_root", True)


if __name__ == "__main__":
    rostest.rosrun("selfview", "camera_chain", CameraChain, sys.argv)
