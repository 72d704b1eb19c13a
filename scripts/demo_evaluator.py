#!/usr/bin/env python3
"""The demo's evaluator: compares the node's gripper -> camera tf with the simulator's truth frame.

Prints one line per second (mode, delta, d, error against the truth), then a summary table per phase
of the timeline, and with ~out_dir writes drift.png (true and estimated camera drift, error over time),
frame.png (one annotated ~debug_image) and errors.csv. Exits after ~duration_s.
"""
import math
import os
import threading

import numpy as np
import rospy
import tf2_ros
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Image
from tf2_msgs.msg import TFMessage


def mat(t):
    q = t.transform.rotation
    x, y, z, w = q.x, q.y, q.z, q.w
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
    return M


def angle_deg(R):
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))))


def diff(A, B):
    """(mm, deg) of B^-1 A."""
    D = np.linalg.inv(B) @ A
    return 1e3 * np.linalg.norm(D[:3, 3]), angle_deg(D[:3, :3])


class Evaluator:
    def __init__(self):
        self.duration = rospy.get_param("~duration_s", 20.0)
        self.out_dir = rospy.get_param("~out_dir", "")
        self.frame_at = rospy.get_param("~frame_at_s", 10.0)
        tl = rospy.get_param("~timeline", "")
        self.events = []
        if tl:
            with open(tl) as f:
                self.events = [(e["t_s"], e.get("name", "?")) for e in (yaml.safe_load(f) or {}).get("events", [])]
        self.buf = tf2_ros.Buffer(rospy.Duration(120.0))
        self.listener = tf2_ros.TransformListener(self.buf)
        self.lock = threading.Lock()
        self.rows = []  # (t, err_mm, err_deg, true_drift_deg, est_drift_deg, true_drift_mm, est_drift_mm)
        self.pending = []
        self.truth0 = None
        self.diag = {}
        self.frame_saved = False
        self.t0 = None
        rospy.Subscriber("/tf", TFMessage, self.on_tf, queue_size=200)
        rospy.Subscriber("/diagnostics", DiagnosticArray, self.on_diag, queue_size=10)
        self.img_sub = rospy.Subscriber("/selfview/debug_image", Image, self.on_image, queue_size=1) if self.out_dir else None

    def on_tf(self, msg):
        for t in msg.transforms:
            if t.header.frame_id == "gripper" and t.child_frame_id == "camera_optical_frame":
                with self.lock:
                    self.pending.append(t)

    def on_diag(self, msg):
        for s in msg.status:
            if "selfview" in s.name:
                with self.lock:
                    self.diag = {kv.key: kv.value for kv in s.values}
                    self.diag["_level"] = s.level
                    self.diag["_message"] = s.message

    def on_image(self, msg):
        if self.frame_saved or self.t0 is None or rospy.Time.now().to_sec() - self.t0 < self.frame_at:
            return
        self.frame_saved = True
        img = np.frombuffer(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)[:, : 3 * msg.width]
        img = img.reshape(msg.height, msg.width, 3)[:, :, ::-1]  # bgr8 -> rgb
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        plt.imsave(os.path.join(self.out_dir, "frame.png"), np.ascontiguousarray(img))
        rospy.loginfo("selfview demo: wrote %s", os.path.join(self.out_dir, "frame.png"))
        self.img_sub.unregister()

    def drain(self):
        with self.lock:
            todo, self.pending = self.pending, []
        for est in todo:
            try:
                tru = self.buf.lookup_transform("gripper", "camera_optical_frame_truth", est.header.stamp,
                                                rospy.Duration(0.2))
            except tf2_ros.TransformException:
                continue
            E, T = mat(est), mat(tru)
            if self.truth0 is None:
                self.truth0 = T
            e_mm, e_deg = diff(E, T)
            td_mm, td_deg = diff(T, self.truth0)
            ed_mm, ed_deg = diff(E, self.truth0)
            self.rows.append((est.header.stamp.to_sec() - self.t0, e_mm, e_deg, td_deg, ed_deg, td_mm, ed_mm))

    def run(self):
        start = None
        while not rospy.is_shutdown() and start is None:
            start = rospy.get_param("/selfview/sim/start_time", None)
            rospy.sleep(0.05)
        self.t0 = start
        print("selfview demo: simulated camera started; timeline: " +
              ", ".join("%s at %.1f s" % (n, t) for t, n in self.events), flush=True)
        print("%6s  %-11s %9s %9s %7s %10s %10s %6s" % ("t [s]", "mode", "delta°", "d [mm]", "tf/s", "err [mm]",
                                                         "err [°]", "diag"), flush=True)
        names = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
        next_print = 1.0
        while not rospy.is_shutdown():
            rospy.sleep(0.05)
            self.drain()
            now = rospy.Time.now().to_sec() - self.t0
            if now >= next_print:
                recent = [r for r in self.rows if now - 1.0 <= r[0] < now]
                with self.lock:
                    d = dict(self.diag)
                err_mm = "%.4f" % max(r[1] for r in recent) if recent else "-"
                err_deg = "%.5f" % max(r[2] for r in recent) if recent else "-"
                print("%6.1f  %-11s %9s %9s %7d %10s %10s %6s" % (
                    now, d.get("mode", "-"), d.get("delta (deg)", "-"), d.get("d (mm)", "-"), len(recent), err_mm,
                    err_deg, names.get(d.get("_level"), "-")), flush=True)
                next_print += 1.0
            if self.duration > 0 and now >= self.duration:
                break
        self.summary()

    def summary(self):
        bounds = [0.0] + [t for t, _ in self.events] + [self.duration]
        labels = ["start"] + [n for _, n in self.events]
        print("\nselfview demo summary (error of the published tf against the truth frame, per phase; the first "
              "0.5 s after an event are the transient)")
        print("| phase | from [s] | to [s] | tf/s | median err [mm] | max err [mm] | median err [°] | max err [°] |")
        print("|---|---|---|---|---|---|---|---|")
        for i, lab in enumerate(labels):
            a, b = bounds[i], bounds[i + 1]
            rs = [r for r in self.rows if a + 0.5 <= r[0] < b]
            if not rs:
                print("| %s | %.1f | %.1f | 0 | - | - | - | - |" % (lab, a, b))
                continue
            e = np.array([r[1] for r in rs])
            g = np.array([r[2] for r in rs])
            print("| %s | %.1f | %.1f | %.1f | %.4f | %.4f | %.5f | %.5f |" % (
                lab, a, b, len(rs) / max(1e-9, b - a - 0.5), np.median(e), e.max(), np.median(g), g.max()))
        if self.out_dir:
            self.write_outputs()

    def write_outputs(self):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        os.makedirs(self.out_dir, exist_ok=True)
        a = np.array(self.rows) if self.rows else np.zeros((0, 7))
        np.savetxt(os.path.join(self.out_dir, "errors.csv"), a, delimiter=",", fmt="%.6f",
                   header="t_s,err_mm,err_deg,true_drift_deg,est_drift_deg,true_drift_mm,est_drift_mm", comments="")
        fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        ax[0].plot(a[:, 0], a[:, 3], "k-", lw=2, label="true camera drift")
        ax[0].plot(a[:, 0], a[:, 4], "r.", ms=2, label="published estimate")
        ax[0].set_ylabel("rotation from start [°]")
        ax[0].legend(loc="upper left")
        ax[1].semilogy(a[:, 0], np.maximum(a[:, 1], 1e-5), "b.", ms=2, label="position error [mm]")
        ax[1].axhline(0.05, color="b", ls="--", lw=0.8)
        ax[1].semilogy(a[:, 0], np.maximum(a[:, 2], 1e-6), "g.", ms=2, label="rotation error [°]")
        ax[1].axhline(0.01, color="g", ls="--", lw=0.8)
        ax[1].set_xlabel("time [s]")
        ax[1].set_ylabel("error against truth")
        ax[1].legend(loc="upper right")
        for t, n in self.events:
            for x in ax:
                x.axvline(t, color="grey", lw=0.6)
            ax[0].annotate(n, (t, ax[0].get_ylim()[1]), fontsize=7, rotation=90, va="top", ha="right")
        fig.tight_layout()
        fig.savefig(os.path.join(self.out_dir, "drift.png"), dpi=110)
        print("selfview demo: wrote %s, %s" % (os.path.join(self.out_dir, "drift.png"),
                                               os.path.join(self.out_dir, "errors.csv")), flush=True)


if __name__ == "__main__":
    rospy.init_node("demo_evaluator")
    Evaluator().run()
