#!/usr/bin/env python3
"""static_tf.py x y z qx qy qz qw parent child: one static transform (Debian's tf2_ros lacks
static_transform_publisher's binary)."""
import sys

import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped

if __name__ == "__main__":
    argv = rospy.myargv(sys.argv)[1:]
    if len(argv) != 9:
        sys.exit("usage: static_tf.py x y z qx qy qz qw parent child")
    rospy.init_node("static_tf", anonymous=True)
    t = TransformStamped()
    t.header.stamp = rospy.Time.now()
    t.header.frame_id, t.child_frame_id = argv[7], argv[8]
    (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
     t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w) = map(float, argv[:7])
    b = tf2_ros.StaticTransformBroadcaster()
    b.sendTransform(t)
    rospy.spin()
