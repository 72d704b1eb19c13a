"""Helpers shared by the Python rostests."""
import os


def find_exe(name):
    """The package's executable `name` from the catkin workspace (CMAKE_PREFIX_PATH)."""
    for d in os.environ.get("CMAKE_PREFIX_PATH", "").split(":"):
        p = os.path.join(d, "lib", "selfview", name)
        if os.path.exists(p):
            return p
    raise RuntimeError(name + " not found on CMAKE_PREFIX_PATH")
