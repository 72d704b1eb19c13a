#!/usr/bin/env python3
"""The nodelet selfview/SelfViewNodelet publishes the gripper -> camera tf (and it agrees with the truth)."""
import math
import sys
import unittest

import rospy
import rostest
import tf2_ros


class Nodelet(unittest.TestCase):
    def test_tf_from_the_nodelet(self):
        rospy.init_node("test_nodelet")
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        deadline = rospy.Time.now() + rospy.Duration(40.0)
        est = None
        while not rospy.is_shutdown() and rospy.Time.now() < deadline:
            try:
                est = buf.lookup_transform("gripper", "camera_optical_frame", rospy.Time(0))
                break
            except (tf2_ros.LookupException, tf2_ros.ExtrapolationException, tf2_ros.ConnectivityException):
                rospy.sleep(0.1)
        self.assertIsNotNone(est, "no gripper -> camera_optical_frame tf from the nodelet")
        tru = buf.lookup_transform("gripper", "camera_optical_frame_truth", est.header.stamp, rospy.Duration(2.0))
        a, b = est.transform.translation, tru.transform.translation
        err_mm = 1e3 * math.sqrt((a.x - b.x) ** 2 + (a.y - b.y) ** 2 + (a.z - b.z) ** 2)
        self.assertLess(err_mm, 0.1)


if __name__ == "__main__":
    rostest.rosrun("selfview", "nodelet_sim", Nodelet, sys.argv)
