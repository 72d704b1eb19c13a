#!/usr/bin/env python3
"""A missing or bad calibration file is a clear fatal error at start naming the file and key."""
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import rospkg
import rostest

from selfview_rostest_util import find_exe


def find_node():
    return find_exe("selfview_node")


def run(*params, name="selfview_bad"):
    # Private parameters given as _key:= stay on the parameter server: a case that sets a key the
    # others do not set runs under a name of its own.
    r = subprocess.run([find_node(), "__name:=" + name] + list(params), capture_output=True, text=True,
                       timeout=30)
    return r.returncode, r.stdout + r.stderr


class BadFile(unittest.TestCase):
    def setUp(self):
        self.pkg = rospkg.RosPack().get_path("selfview")
        self.dir = tempfile.mkdtemp(prefix="selfview_bad_")
        self.addCleanup(shutil.rmtree, self.dir, ignore_errors=True)
        # A good set of files from the scenario, then one of them broken.
        subprocess.run([find_exe("selfview"), "export-config",
                        os.path.join(self.pkg, "config", "scenarios", "paper.yaml"), "--out", self.dir],
                       check=True, capture_output=True)

    def files(self):
        return ["_camera_file:=" + os.path.join(self.dir, "camera.yaml"),
                "_gripper_file:=" + os.path.join(self.dir, "gripper.yaml"),
                "_hand_eye_file:=" + os.path.join(self.dir, "hand_eye.yaml"), "_source:=topic"]

    def test_missing_file_names_it(self):
        missing = os.path.join(self.dir, "nope", "camera.yaml")
        code, out = run(*(self.files()[1:] + ["_camera_file:=" + missing]))
        self.assertEqual(code, 1, out)
        self.assertIn(missing, out)

    def test_bad_key_names_file_and_key(self):
        cam = os.path.join(self.dir, "camera.yaml")
        text = open(cam).read()
        import re
        text2 = re.sub(r"(?m)^fx:.*$", "fx: .nan", text)
        self.assertNotEqual(text, text2, "camera.yaml has no fx key to break")
        open(cam, "w").write(text2)
        code, out = run(*self.files())
        self.assertEqual(code, 1, out)
        self.assertIn("camera.yaml", out)
        self.assertIn("fx", out)

    def test_unknown_source_is_named(self):
        code, out = run(*(self.files()[:3] + ["_source:=kinect"]))
        self.assertEqual(code, 1, out)
        self.assertIn("'kinect' is not one of sim, v4l2, topic", out)

    def test_missing_v4l2_device_is_fatal_and_named(self):
        code, out = run(*(self.files()[:3] + ["_source:=v4l2", "_v4l2/device:=/dev/video_selfview_none"]))
        self.assertEqual(code, 1, out)
        self.assertIn("/dev/video_selfview_none", out)

    def test_camera_info_url_refusals_name_it(self):
        # usb_cam's camera_info_url in place of camera_file: an ost.yaml that selfview export-camera-info wrote,
        # then broken; each refusal is fatal at start and names the parameter and the URL.
        import yaml
        ost = os.path.join(self.dir, "ost.yaml")
        subprocess.run([find_exe("selfview"), "export-camera-info", os.path.join(self.dir, "camera.yaml"), "--out", ost],
                       check=True, capture_output=True)
        good = yaml.safe_load(open(ost))
        rest = self.files()[1:]

        code, out = run(*(self.files() + ["_camera_info_url:=file://" + ost]), name="selfview_bad_url_both")
        self.assertEqual(code, 1, out)
        self.assertIn("give one", out)

        missing = "file://" + os.path.join(self.dir, "nope", "ost.yaml")
        code, out = run(*(rest + ["_camera_info_url:=" + missing]), name="selfview_bad_url_missing")
        self.assertEqual(code, 1, out)
        self.assertIn(missing, out)
        self.assertIn("camera_info_url", out)

        def broken(name, change):
            d = yaml.safe_load(yaml.safe_dump(good))
            change(d)
            p = os.path.join(self.dir, name)
            yaml.safe_dump(d, open(p, "w"))
            return "file://" + p

        uncalibrated = broken("ost_zero_k.yaml", lambda d: d["camera_matrix"].update(data=[0.0] * 9))
        code, out = run(*(rest + ["_camera_info_url:=" + uncalibrated]), name="selfview_bad_url_zero_k")
        self.assertEqual(code, 1, out)
        self.assertIn(uncalibrated, out)
        self.assertIn("not a camera calibration", out)

        tangential = broken("ost_tangential.yaml", lambda d: d["distortion_coefficients"]["data"].__setitem__(2, 2e-3))
        code, out = run(*(rest + ["_camera_info_url:=" + tangential]), name="selfview_bad_url_tangential")
        self.assertEqual(code, 1, out)
        self.assertIn(tangential, out)
        self.assertIn("0.05", out)

    def test_good_files_start(self):
        p = subprocess.Popen([find_node(), "__name:=selfview_good"] + self.files(), stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        try:
            p.wait(timeout=4)
            self.fail("the node exited with good files: " + p.stdout.read())
        except subprocess.TimeoutExpired:
            pass
        finally:
            p.terminate()
            p.wait(timeout=10)


if __name__ == "__main__":
    rostest.rosrun("selfview", "node_bad_file", BadFile, sys.argv)
