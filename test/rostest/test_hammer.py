#!/usr/bin/env python3
"""Hammer: the node on the simulated camera at 30 Hz while ~save, ~reset, ~calibrate_offline and
dynamic_reconfigure's set_parameters are each called from a thread of their own at 50 Hz.

Phase 1 (QUIET_S): only ~save and set_parameters (toggling `filter`, and update_limit_deg by 0.01 deg).
Neither touches the estimate, so the tf must keep its rate: >= min_tf_rate tf/s (the camera's 30 Hz
less dropped frames), and no two consecutive tf stamps further apart than the node's stale_after_s.
Phase 2 (ALL_S): all four. ~calibrate_offline makes the camera park for a PCC frame and ~reset returns to
the reference, so the tf rate is not bounded there; the node must still send >= min_tf_rate_all_four tf/s
(1; 0 in the sanitizer runs, where each PCC solve takes about as long as the next call waits).
Phase 3 (RECOVER_S): no calls; the tf is back at >= min_tf_rate.
Throughout: the node stays the same live process; every call answers (success, or a refusal with its
reason) within call_timeout_s (~calibrate_offline: offline_timeout_s more), never an exception or a hang;
set_parameters answers with the value asked for in force; hand_eye.yaml (the reference) stays
byte-identical, and the ~save target is a whole, loadable file at the end."""
import hashlib
import os
import sys
import threading
import time
import unittest
import xmlrpc.client

import rospy
import rostest
import yaml
from dynamic_reconfigure.msg import BoolParameter, Config, DoubleParameter
from dynamic_reconfigure.srv import Reconfigure
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

QUIET_S, ALL_S, RECOVER_S = 8.0, 20.0, 6.0
RATE_HZ = 50.0
SETTLE_S = 1.0  # the start of a phase, not judged (calls already queued in the node)


def digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


class Caller:
    """Calls one service at RATE_HZ on a thread of its own while `run` is set; records each call as
    (start, end, answered, what) and the start of the call in flight (a hang shows as an old one)."""

    def __init__(self, name, call):
        self.name, self.call = name, call
        self.calls, self.lock = [], threading.Lock()
        self.in_flight = None
        self.run = False
        self.thread = None

    def start(self):
        self.run = True
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def loop(self):
        k = 0
        while self.run and not rospy.is_shutdown():
            t0 = time.time()
            with self.lock:
                self.in_flight = t0
            try:
                ok, what = self.call(k)
            except Exception as e:  # rospy.ServiceException, a lost connection: no answer
                ok, what = None, "%s: %s" % (type(e).__name__, e)
            t1 = time.time()
            with self.lock:
                self.in_flight = None
                self.calls.append((t0, t1, ok, what))
            k += 1
            time.sleep(max(0.0, 1.0 / RATE_HZ - (t1 - t0)))

    def stop(self, timeout):
        self.run = False
        self.thread.join(timeout)
        return not self.thread.is_alive()

    def oldest_in_flight(self):
        with self.lock:
            return None if self.in_flight is None else time.time() - self.in_flight


class Hammer(unittest.TestCase):
    def test_hammer(self):
        rospy.init_node("test_hammer")
        node = rospy.get_param("~node")
        min_rate = float(rospy.get_param("~min_tf_rate"))
        call_timeout = float(rospy.get_param("~call_timeout_s"))
        min_rate_all_four = float(rospy.get_param("~min_tf_rate_all_four"))
        ns = "/" + node + "/"
        tfs, lock = [], threading.Lock()  # stamps (s) of the gripper -> camera_optical_frame tf

        def on_tf(m):
            with lock:
                tfs.extend(t.header.stamp.to_sec() for t in m.transforms
                           if t.child_frame_id == "camera_optical_frame" and t.header.frame_id == "gripper")

        rospy.Subscriber("/tf", TFMessage, on_tf, queue_size=1000)
        for s in ("save", "reset", "calibrate_offline", "set_parameters"):
            rospy.wait_for_service(ns + s, timeout=120.0)
        end = time.time() + 120.0
        while not rospy.has_param(ns + "sim/start_time") and time.time() < end:
            time.sleep(0.05)
        while time.time() < end:
            with lock:
                if len(tfs) >= 10:
                    break
            time.sleep(0.05)
        self.assertLess(time.time(), end, "no tf from the node")
        stale_after_s = float(rospy.get_param(ns + "stale_after_s"))
        offline_timeout_s = float(rospy.get_param(ns + "offline_timeout_s"))
        limit0 = float(rospy.get_param(ns + "update_limit_deg"))
        config_dir = rospy.get_param(ns + "sim/config_dir")
        reference = os.path.join(config_dir, "hand_eye.yaml")
        saved = os.path.join(config_dir, "hand_eye.online.yaml")
        before = digest(reference)
        pid = self.pid(node)

        save = rospy.ServiceProxy(ns + "save", Trigger)
        reset = rospy.ServiceProxy(ns + "reset", Trigger)
        offline = rospy.ServiceProxy(ns + "calibrate_offline", Trigger)
        reconf = rospy.ServiceProxy(ns + "set_parameters", Reconfigure)

        def trigger(proxy, refusal_words):
            def call(_k):
                r = proxy()
                # A refusal must say why: success, or a message with one of the words its refusals use.
                clear = r.success or any(w in r.message for w in refusal_words)
                return (True if clear else False), ("ok " if r.success else "refused ") + r.message
            return call

        def set_parameters(k):
            want_filter, want_limit = k % 2 == 1, limit0 + 0.01 * (k % 3)
            c = Config(bools=[BoolParameter("filter", want_filter)],
                       doubles=[DoubleParameter("update_limit_deg", want_limit)])
            got = reconf(c).config
            f = [b.value for b in got.bools if b.name == "filter"]
            d = [x.value for x in got.doubles if x.name == "update_limit_deg"]
            ok = f == [want_filter] and len(d) == 1 and abs(d[0] - want_limit) < 1e-9
            return ok, ("ok " if ok else "not in force: ") + "filter %s update_limit_deg %s (asked %s, %.6f)" % (
                f, d, want_filter, want_limit)

        callers = {
            "save": Caller("save", trigger(save, ["not saved", "unchanged"])),
            "set_parameters": Caller("set_parameters", set_parameters),
            "reset": Caller("reset", trigger(reset, ["refused"])),
            "calibrate_offline": Caller("calibrate_offline", trigger(offline, ["refused", "no frame passed"])),
        }
        bound = {n: call_timeout for n in callers}
        bound["calibrate_offline"] = offline_timeout_s + call_timeout

        def watch(seconds):
            """Sleeps `seconds`, failing as soon as a call is in flight longer than its bound."""
            end = time.time() + seconds
            while time.time() < end:
                for n, c in callers.items():
                    age = c.oldest_in_flight()
                    self.assertFalse(age is not None and age > bound[n],
                                     "%s: no answer after %.1f s (a hang)" % (n, age or 0.0))
                time.sleep(0.1)

        try:
            t0 = rospy.get_time()
            callers["save"].start()
            callers["set_parameters"].start()
            watch(QUIET_S)
            t1 = rospy.get_time()
            callers["reset"].start()
            callers["calibrate_offline"].start()
            watch(ALL_S)
            t2 = rospy.get_time()
        finally:
            stopped = {n: c.stop(bound[n] + 1.0) for n, c in callers.items()}
        self.assertEqual([n for n, s in stopped.items() if not s], [], "calls that never returned")
        t3 = rospy.get_time()
        time.sleep(RECOVER_S)
        t4 = rospy.get_time()

        with lock:
            stamps = sorted(tfs)

        def window(a, b):
            w = [s for s in stamps if a <= s < b]
            gaps = [y - x for x, y in zip(w, w[1:])]
            return len(w) / (b - a), max(gaps) if gaps else float("inf"), len(w)

        rate1, gap1, n1 = window(t0 + SETTLE_S, t1)
        rate2, gap2, n2 = window(t1 + SETTLE_S, t2)
        rate3, gap3, n3 = window(t3 + SETTLE_S, t4)
        report = ["tf: save+set_parameters %.1f/s (longest gap %.3f s), all four %.1f/s (%.3f s), after %.1f/s"
                  " (%.3f s)" % (rate1, gap1, rate2, gap2, rate3, gap3)]
        checks = []
        for n, c in callers.items():
            with c.lock:
                calls = list(c.calls)
            dts = [t1_ - t0_ for (t0_, t1_, _, _) in calls]
            bad = [(what) for (_, _, ok, what) in calls if ok is not True]
            slow = [dt for dt in dts if dt > bound[n]]
            n_ok = sum(1 for (_, _, ok, what) in calls if what.startswith("ok "))
            report.append("%s: %d calls (%d succeeded), longest %.3f s" % (n, len(calls), n_ok, max(dts or [0.0])))
            checks.append((n, calls, bad, slow, n_ok))
        print("[hammer] " + "; ".join(report))
        for n, calls, bad, slow, n_ok in checks:
            self.assertGreaterEqual(len(calls), 20, "%s: only %d calls" % (n, len(calls)))
            self.assertEqual(bad[:5], [], "%s: %d calls without a clear answer" % (n, len(bad)))
            self.assertEqual(slow, [], "%s: answers slower than %.1f s" % (n, bound[n]))
            if n in ("save", "set_parameters"):
                self.assertGreater(n_ok, 0, n + " never succeeded")
        self.assertGreaterEqual(rate1, min_rate, "tf rate under ~save and set_parameters")
        self.assertLessEqual(gap1, stale_after_s, "tf gap under ~save and set_parameters")
        self.assertGreaterEqual(rate2, min_rate_all_four, "tf rate while all four services were called")
        self.assertGreaterEqual(rate3, min_rate, "tf rate after the hammer")

        self.assertEqual(self.pid(node), pid, "the node is not the process it was")
        self.assertEqual(digest(reference), before, "hand_eye.yaml (the reference) changed")
        self.assertTrue(os.path.exists(saved), "~save succeeded but wrote no " + saved)
        he = yaml.safe_load(open(saved))
        self.assertEqual(len(he["cam_from_gripper"]), 16, saved + " is not a whole hand_eye file")

    def pid(self, node):
        """The node's process id through its XML-RPC API (fails when the node is gone)."""
        code, _, uri = rospy.get_master().lookupNode("/" + node)
        self.assertEqual(code, 1, "the master does not know /" + node)
        code, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/test_hammer")
        self.assertEqual(code, 1, "/" + node + " does not answer getPid")
        os.kill(pid, 0)
        return pid


if __name__ == "__main__":
    rostest.rosrun("selfview", "node_hammer", Hammer, sys.argv)
