"""Helpers shared by the Python rostests."""
import os


def find_exe(name):
    """The package's executable `name` from the catkin workspace (CMAKE_PREFIX_PATH)."""
    for d in os.environ.get("CMAKE_PREFIX_PATH", "").split(":"):
        p = os.path.join(d, "lib", "selfview", name)
        if os.path.exists(p):
            return p
    raise RuntimeError(name + " not found on CMAKE_PREFIX_PATH")


def exported_scenario(prefix, render=True):
    """A temporary directory with the paper scenario's camera.yaml, gripper.yaml,
    hand_eye.yaml and (render) one rendered on-line frame; returns (dir, grey
    uint8 image or None, true cam_from_gripper 4x4 or None). The directory is removed when the
    test process ends."""
    import atexit
    import json
    import shutil
    import subprocess
    import tempfile

    import numpy as np
    import rospkg

    pkg = rospkg.RosPack().get_path("selfview")
    d = tempfile.mkdtemp(prefix=prefix)
    atexit.register(shutil.rmtree, d, ignore_errors=True)
    scenario = os.path.join(pkg, "config", "scenarios", "paper.yaml")
    subprocess.run([find_exe("selfview"), "export-config", scenario, "--out", d], check=True, capture_output=True)
    if not render:
        return d, None, None
    subprocess.run([find_exe("selfview"), "render", scenario, "--kind", "online", "--count", "1", "--out", d],
                   check=True, capture_output=True)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.image
    truth = np.array(json.load(open(os.path.join(d, "online_0000.json")))["cam_from_gripper"])
    grey = matplotlib.image.imread(os.path.join(d, "online_0000.png"))
    if grey.dtype != np.uint8:
        grey = np.round(grey * 255.0).astype(np.uint8)
    if grey.ndim == 3:
        grey = grey[:, :, 0]
    return d, grey, truth


def start_topic_node(name, d, **params):
    """The node `name` as launch/selfview.launch starts it (config/selfview.yaml and
    config/online.yaml), on source `topic` /NAME_images with the files in `d`;
    `params` override (private names, '/' as '__', e.g. plate__rows=1). The tests count measured
    transforms: neither the reference nor held ones are sent unless `hold_tf_rate_hz` is given."""
    import subprocess

    import rospkg
    import rospy
    import yaml

    pkg = rospkg.RosPack().get_path("selfview")
    p = yaml.safe_load(open(os.path.join(pkg, "config", "selfview.yaml")))
    p.update({"source": "topic", "online_file": os.path.join(pkg, "config", "online.yaml"),
              "camera_file": os.path.join(d, "camera.yaml"), "gripper_file": os.path.join(d, "gripper.yaml"),
              "hand_eye_file": os.path.join(d, "hand_eye.yaml")})
    p["topic"] = {"image": "/" + name + "_images", "transport": "raw", "camera_info": False}
    p["hold_tf_rate_hz"] = 0.0
    for k, v in params.items():
        keys = k.split("__")
        node = p
        for kk in keys[:-1]:
            node = node.setdefault(kk, {})
        node[keys[-1]] = v
    rospy.set_param("/" + name, p)
    return subprocess.Popen([find_exe("selfview_node"), "__name:=" + name], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def image_msg(grey, stamp, encoding="mono8"):
    """A sensor_msgs/Image of a uint8 (h, w) or (h, w, c) array."""
    from sensor_msgs.msg import Image

    h, w = grey.shape[:2]
    c = 1 if grey.ndim == 2 else grey.shape[2]
    m = Image(height=h, width=w, encoding=encoding, step=w * c * grey.dtype.itemsize, data=grey.tobytes())
    m.header.stamp = stamp
    m.header.frame_id = "camera_optical_frame"
    return m
