#!/usr/bin/env python3
"""The node on the topic source: the parameters in force are config/online.yaml's; ~save never touches the
off-line reference and refuses while lost; ~calibrate_offline with a bad plate fails cleanly and blocks no
other service; hand_eye.yaml's camera is the one used; a V4L2 size that is not camera.yaml's is refused."""
import hashlib
import os
import sys
import threading
import time
import unittest

import numpy as np
import rospkg
import rospy
import rostest
import yaml
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage
from sensor_msgs.msg import Image

from selfview_rostest_util import exported_scenario, image_msg, start_topic_node

# The settings dynamic_reconfigure serves (cfg/Selfview.cfg) and their keys in config/online.yaml.
RECONFIGURABLE = ["update_limit_deg", "update_limit_mm", "recalibrate_limit_deg", "recalibrate_limit_mm",
                  "max_prediction_offset_px", "max_reprojection_px", "max_residual_px", "min_corners", "filter",
                  "filter_time_constant_s", "jump_threshold", "stale_after_s", "lost_after_s", "sigma_px"]


def digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


class Images:
    """Publishes one image at 10 Hz with fresh stamps, collects the tf."""

    def __init__(self, name, grey):
        self.pub = rospy.Publisher("/" + name + "_images", Image, queue_size=2)
        self.grey, self.tfs, self.lock, self.run = grey, [], threading.Lock(), True
        self.sub = rospy.Subscriber("/tf", TFMessage, self.on_tf, queue_size=100)
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def on_tf(self, m):
        with self.lock:
            self.tfs.extend(t for t in m.transforms if t.child_frame_id == "camera_optical_frame")

    def loop(self):
        while self.run and not rospy.is_shutdown():
            self.pub.publish(image_msg(self.grey, rospy.Time.now()))
            time.sleep(0.1)

    def count(self):
        with self.lock:
            return len(self.tfs)

    def last(self):
        with self.lock:
            return self.tfs[-1] if self.tfs else None

    def wait_tf(self, n, timeout):
        end = time.time() + timeout
        while time.time() < end and self.count() < n:
            time.sleep(0.05)
        return self.count() >= n

    def stop(self):
        self.run = False
        self.thread.join()
        self.sub.unregister()
        self.pub.unregister()


def call(name, srv, timeout=20.0):
    rospy.wait_for_service("/" + name + "/" + srv, timeout=timeout)
    return rospy.ServiceProxy("/" + name + "/" + srv, Trigger)()


def generated_config_module():
    """selfview.cfg.SelfviewConfig, the module dynamic_reconfigure generates into the devel space.

    A fresh workspace caches its PYTHONPATH when it is first configured, before that module
    exists, so the test also looks in each CMAKE_PREFIX_PATH entry's lib/python3/dist-packages.
    """
    try:
        from selfview.cfg import SelfviewConfig
        return SelfviewConfig
    except ImportError:
        pass
    for prefix in os.environ.get("CMAKE_PREFIX_PATH", "").split(os.pathsep):
        d = os.path.join(prefix, "lib", "python3", "dist-packages")
        if os.path.isfile(os.path.join(d, "selfview", "cfg", "SelfviewConfig.py")):
            sys.path.insert(0, d)
            from selfview.cfg import SelfviewConfig
            return SelfviewConfig
    raise ImportError("selfview.cfg.SelfviewConfig: not on sys.path nor under CMAKE_PREFIX_PATH=%r"
                      % os.environ.get("CMAKE_PREFIX_PATH", ""))


class DataSafety(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_data_safety")
        cls.pkg = rospkg.RosPack().get_path("selfview")
        cls.dir, cls.grey, cls.truth = exported_scenario("selfview_safety_")

    def setUp(self):
        self.node = None

    def tearDown(self):
        if self.node is not None:
            if self.node.poll() is None:
                self.node.terminate()
                self.node.wait(timeout=10)

    def alive(self):
        self.assertIsNone(self.node.poll(), "the node died:\n" + (self.node.stdout.read() if self.node.poll() is not None else ""))

    def test_parameters_in_force_are_online_yaml(self):
        name = "selfview_params"
        self.node = start_topic_node(name, self.dir)
        rospy.wait_for_service("/" + name + "/set_parameters", timeout=20.0)
        import dynamic_reconfigure.client
        served = dynamic_reconfigure.client.Client(name, timeout=10.0).get_configuration(timeout=10.0)
        online = yaml.safe_load(open(os.path.join(self.pkg, "config", "online.yaml")))
        given = yaml.safe_load(open(os.path.join(self.pkg, "config", "selfview.yaml")))
        for key in RECONFIGURABLE:
            want = given[key] if key in given else online[key]  # selfview.yaml overrides a few (filter)
            on_server = rospy.get_param("/" + name + "/" + key)
            self.assertAlmostEqual(float(on_server), float(want), places=9,
                                   msg="parameter %s on the server: %s, config/online.yaml: %s" % (key, on_server, want))
            self.assertAlmostEqual(float(served[key]), float(want), places=9,
                                   msg="%s in force (dynamic_reconfigure): %s, config/online.yaml: %s" % (key, served[key], want))
        # A parameter given to the node wins over the file, and is what is in force.
        self.node.terminate()
        self.node.wait(timeout=10)
        self.node = start_topic_node(name, self.dir, max_prediction_offset_px=42.0)
        rospy.wait_for_service("/" + name + "/set_parameters", timeout=20.0)
        served = dynamic_reconfigure.client.Client(name, timeout=10.0).get_configuration(timeout=10.0)
        self.assertAlmostEqual(served["max_prediction_offset_px"], 42.0)
        self.assertAlmostEqual(served["update_limit_deg"], online["update_limit_deg"], places=9)

    def test_cfg_defaults_are_online_yaml(self):
        # rqt_reconfigure's "defaults" are the generated module's: the same numbers.
        SelfviewConfig = generated_config_module()
        online = yaml.safe_load(open(os.path.join(self.pkg, "config", "online.yaml")))
        defaults = SelfviewConfig.defaults
        for key in RECONFIGURABLE:
            self.assertAlmostEqual(float(defaults[key]), float(online[key]), places=6,
                                   msg="cfg/Selfview.cfg default of %s: %s, config/online.yaml: %s" % (key, defaults[key], online[key]))

    def test_save_while_lost_refuses_and_leaves_the_files(self):
        name = "selfview_save_lost"
        d, _, _ = exported_scenario("selfview_save_lost_", render=False)
        ref = os.path.join(d, "hand_eye.yaml")
        before = digest(ref)
        self.node = start_topic_node(name, d, lost_after_s=1.0, stale_after_s=0.3)
        time.sleep(2.0)  # no image at all: lost by the wall clock
        r = call(name, "save")
        self.assertFalse(r.success, "~save while lost: " + r.message)
        self.assertIn("lost", r.message)
        self.assertEqual(digest(ref), before, "hand_eye.yaml changed")
        self.assertFalse(os.path.exists(os.path.join(d, "hand_eye.online.yaml")))
        self.alive()

    def test_save_never_overwrites_the_reference(self):
        name = "selfview_save"
        ref = os.path.join(self.dir, "hand_eye.yaml")
        before = digest(ref)
        self.node = start_topic_node(name, self.dir)
        imgs = Images(name, self.grey)
        try:
            self.assertTrue(imgs.wait_tf(5, 30.0), "no tf from the topic images")
            r = call(name, "save")
        finally:
            imgs.stop()
        self.assertTrue(r.success, r.message)
        target = os.path.join(self.dir, "hand_eye.online.yaml")
        self.assertIn(target, r.message)
        self.assertTrue(os.path.exists(target))
        self.assertEqual(digest(ref), before, "~save overwrote the off-line reference hand_eye.yaml")
        # Naming the reference as the save file is refused at start, naming both.
        self.node.terminate()
        self.node.wait(timeout=10)
        self.node = start_topic_node(name, self.dir, save_file=ref)
        out, _ = self.node.communicate(timeout=30)
        self.assertNotEqual(self.node.returncode, 0)
        self.assertIn("save_file", out)

    def test_plate_rows_1_calibrate_offline_fails_cleanly(self):
        name = "selfview_plate"
        self.node = start_topic_node(name, self.dir, plate__rows=1, offline_timeout_s=2.0)
        imgs = Images(name, self.grey)
        try:
            self.assertTrue(imgs.wait_tf(3, 30.0), "no tf from the topic images")
            r = call(name, "calibrate_offline")
            self.assertFalse(r.success, r.message)
            self.assertIn("plate/rows", r.message)
            n = imgs.count()
            time.sleep(1.0)
            self.assertGreater(imgs.count(), n, "tf stopped after ~calibrate_offline")
        finally:
            imgs.stop()
        self.alive()

    def test_calibrate_offline_blocks_no_other_service(self):
        name = "selfview_offline_wait"
        self.node = start_topic_node(name, self.dir, offline_timeout_s=4.0)
        rospy.wait_for_service("/" + name + "/reset", timeout=20.0)
        result = {}
        t = threading.Thread(target=lambda: result.update(r=call(name, "calibrate_offline")), daemon=True)
        t0 = time.time()
        t.start()  # no frame comes: it waits offline_timeout_s
        time.sleep(0.5)
        r = call(name, "reset")
        dt = time.time() - t0
        self.assertTrue(r.success, r.message)
        self.assertLess(dt, 2.0, "~reset waited %.1f s for ~calibrate_offline" % dt)
        t.join(timeout=10.0)
        self.assertFalse(result["r"].success)
        self.alive()

    def test_hand_eye_camera_is_the_one_used(self):
        # hand_eye.yaml's camera (the single-image calibration's f and kappa) wins over camera.yaml's, as
        # in `selfview track`: with camera.yaml 3% off and the true camera in hand_eye.yaml the tf is right.
        import shutil
        import tempfile
        d = tempfile.mkdtemp(prefix="selfview_cam_")
        self.addCleanup(shutil.rmtree, d, ignore_errors=True)
        for f in ("camera.yaml", "gripper.yaml", "hand_eye.yaml"):
            shutil.copy(os.path.join(self.dir, f), d)
        cam = yaml.safe_load(open(os.path.join(d, "camera.yaml")))
        he = yaml.safe_load(open(os.path.join(d, "hand_eye.yaml")))
        he["camera"] = dict(cam)
        cam["fx"] *= 1.03
        cam["fy"] *= 1.03
        cam.pop("kappa_px2", None)  # kdu stays: kappa_px2 = kdu / fx^2 would no longer agree
        yaml.safe_dump(cam, open(os.path.join(d, "camera.yaml"), "w"))
        yaml.safe_dump(he, open(os.path.join(d, "hand_eye.yaml"), "w"))
        name = "selfview_cam"
        self.node = start_topic_node(name, d)
        imgs = Images(name, self.grey)
        try:
            self.assertTrue(imgs.wait_tf(10, 30.0), "no tf with hand_eye.yaml's camera")
            t = imgs.last().transform.translation
        finally:
            imgs.stop()
        centre = -self.truth[:3, :3].T @ self.truth[:3, 3]
        err = 1e3 * np.linalg.norm(np.array([t.x, t.y, t.z]) - centre)
        self.assertLess(err, 0.2, "camera centre %.3f mm off: camera.yaml's intrinsics were used" % err)

    def test_v4l2_size_must_be_the_calibrated_one(self):
        name = "selfview_v4l2_size"
        self.node = start_topic_node(name, self.dir, source="v4l2", v4l2__width=640, v4l2__height=480,
                                     v4l2__device="/dev/selfview-no-such-device")
        out, _ = self.node.communicate(timeout=30)
        self.assertNotEqual(self.node.returncode, 0)
        self.assertIn("v4l2/width", out)
        self.assertIn("768", out)


if __name__ == "__main__":
    rostest.rosrun("selfview", "data_safety", DataSafety, sys.argv)
