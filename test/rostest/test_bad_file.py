#!/usr/bin/env python3
"""A missing or bad calibration file is a clear fatal error at start naming the file and key."""
import os
import subprocess
import sys
import tempfile
import unittest

import rospkg
import rostest

from selfview_rostest_util import find_exe


def find_node():
    return find_exe("selfview_node")


def run(*params):
    r = subprocess.run([find_node(), "__name:=selfview_bad"] + list(params), capture_output=True, text=True,
                       timeout=30)
    return r.returncode, r.stdout + r.stderr


class BadFile(unittest.TestCase):
    def setUp(self):
        self.pkg = rospkg.RosPack().get_path("selfview")
        self.dir = tempfile.mkdtemp(prefix="selfview_bad_")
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
