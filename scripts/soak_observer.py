#!/usr/bin/env python3
"""The soak run's observer (scripts/soak): what a tf consumer sees of the node.

Subscribes to /tf and to the node's ~debug_image (so the node draws and sends
it every frame), and samples the node's resident set (VmRSS) from /proc. On
SIGTERM it writes OUT.json: the wall arrival time and stamp of every tf for
PARENT -> CHILD, the number of debug images, and the RSS samples.

    soak_observer.py NODE_PID NODE_NAME PARENT CHILD OUT.json
"""
import json
import signal
import sys
import threading
import time

import rospy
from sensor_msgs.msg import Image
from tf2_msgs.msg import TFMessage


def rss_kib(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/%d/status" % pid)


def main():
    pid, node, parent, child, out = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5]
    rospy.init_node("selfview_soak_observer", disable_signals=True)
    lock = threading.Lock()
    tf_wall, tf_stamp, debug = [], [], [0]
    rss = []  # (wall s, KiB)

    def on_tf(msg):
        now = time.monotonic()
        for t in msg.transforms:
            if t.header.frame_id == parent and t.child_frame_id == child:
                with lock:
                    tf_wall.append(now)
                    tf_stamp.append(t.header.stamp.to_sec())

    def on_debug(_msg):
        with lock:
            debug[0] += 1

    rospy.Subscriber("/tf", TFMessage, on_tf, queue_size=1000, tcp_nodelay=True)
    rospy.Subscriber(node + "/debug_image", Image, on_debug, queue_size=2, buff_size=1 << 24)
    # A background job of a script ignores SIGINT, so the end is SIGTERM.
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    t0 = time.monotonic()
    while not stop.is_set():
        try:
            rss.append((time.monotonic() - t0, rss_kib(pid)))
        except (OSError, RuntimeError):
            break  # the node is gone: the report says so
        stop.wait(2.0)
    with lock:
        json.dump({"t0": t0, "tf_wall": [w - t0 for w in tf_wall], "tf_stamp": tf_stamp,
                   "debug_images": debug[0], "rss_kib": rss}, open(out, "w"))


if __name__ == "__main__":
    main()
