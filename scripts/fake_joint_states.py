#!/usr/bin/env python3
"""Stands in for a PUMA-class robot driver in launch/robot_example.launch: slow sinusoidal joint states."""
import math

import rospy
from sensor_msgs.msg import JointState

if __name__ == "__main__":
    rospy.init_node("fake_joint_states")
    pub = rospy.Publisher("joint_states", JointState, queue_size=10)
    names = ["joint_%d" % i for i in range(1, 7)]
    rate = rospy.Rate(50)
    t0 = rospy.Time.now().to_sec()
    while not rospy.is_shutdown():
        t = rospy.Time.now().to_sec() - t0
        js = JointState(name=names, position=[0.4 * math.sin(0.2 * t + i) for i in range(6)])
        js.header.stamp = rospy.Time.now()
        pub.publish(js)
        rate.sleep()
