# Shared by scripts/*: Debian packages, the two builds. Source it, do not run it.
# shellcheck shell=bash
set -euo pipefail

SELFVIEW_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# python3 on PATH may be a pyenv shim without ROS's modules: Debian's first.
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}"
# ccache keys on paths relative to the tree, so clones and worktrees share it.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$SELFVIEW_ROOT}"
JOBS=$(nproc 2>/dev/null || echo 2)

# What the ROS-free core, its tests and benchmarks need.
SELFVIEW_DEBS_CORE=(cmake make g++ pkg-config libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev
  libcli11-dev libgtest-dev libgmock-dev libbenchmark-dev libopencv-dev ccache
  libvisp-dev libceres-dev libv4l-dev opencv-doc)
# What the catkin build of the package needs on top.
SELFVIEW_DEBS_ROS=(catkin ros-core-dev python3-rostest librostest-dev python3-catkin-pkg
  python3-empy
  # the node
  libtf2-ros-dev libtf2-eigen-dev libtf2-geometry-msgs-dev libtf2-msgs-dev python3-tf2-ros
  libgeometry-msgs-dev libsensor-msgs-dev libdiagnostic-msgs-dev libstd-srvs-dev
  libcv-bridge-dev libimage-transport-dev libdiagnostic-updater-dev python3-dynamic-reconfigure
  libdynamic-reconfigure-config-init-mutex-dev libnodelet-dev libnodeletlib-dev libnodeletlib-tools
  pluginlib-dev ros-robot-state-publisher liburdf-dev python3-matplotlib python3-numpy python3-yaml
  python3-rospkg)

log() { printf '[selfview] %s\n' "$*" >&2; }

# ensure_debs PKG...: install the missing Debian packages (as root), or print
# the exact command and stop.
ensure_debs() {
  local missing=() p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" -ne 0 ]; then
    log "missing Debian packages; run:"
    echo "sudo apt-get update && sudo apt-get install -y --no-install-recommends ${missing[*]}"
    exit 1
  fi
  log "installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

# build_core [TARGET...]: the ROS-free core with plain CMake into build/core.
build_core() {
  local bdir="$SELFVIEW_ROOT/build/core" logf="$SELFVIEW_ROOT/build/core-build.log"
  mkdir -p "$bdir"
  {
    cmake -S "$SELFVIEW_ROOT" -B "$bdir" -DSELFVIEW_WITH_ROS=OFF -DCMAKE_BUILD_TYPE=Release \
      -DPYTHON_EXECUTABLE=/usr/bin/python3 &&
      if [ $# -gt 0 ]; then cmake --build "$bdir" -j"$JOBS" --target "$@"; else cmake --build "$bdir" -j"$JOBS"; fi
  } >"$logf" 2>&1 || { tail -n 60 "$logf" >&2; log "core build failed (full log: $logf)"; return 1; }
}

# build_catkin: the package inside an ordinary catkin workspace, build/ws.
build_catkin() {
  local ws="$SELFVIEW_ROOT/build/ws"
  mkdir -p "$ws/src"
  # The package in the workspace is a directory of links to the tree's
  # entries except build/: a link to the whole tree would loop through
  # build/ws, and roslaunch's file search (os.walk, following links) would
  # then find every launch file and script many times over.
  local pkg="$ws/src/selfview" e
  [ -L "$pkg" ] && rm -f "$pkg"
  mkdir -p "$pkg"
  find "$pkg" -maxdepth 1 -type l ! -exec test -e {} \; -delete
  for e in "$SELFVIEW_ROOT"/*; do
    [ "$(basename "$e")" = build ] && continue
    ln -sfn "$e" "$pkg/$(basename "$e")"
  done
  (cd "$ws" && catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCMAKE_BUILD_TYPE=Release -j"$JOBS" "$@")
}

# ros_loopback: ROS on loopback with a free port (ROS_MASTER_URI, ROS_IP), the
# catkin workspace's environment, ROS logs under build/ros_home.
free_port() {
  /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
ros_loopback() {
  local ws="$SELFVIEW_ROOT/build/ws"
  set +u
  # shellcheck disable=SC1091
  source "$ws/devel/setup.bash"
  set -u
  ROS_PORT=$(free_port)
  export ROS_MASTER_URI="http://127.0.0.1:${ROS_PORT}" ROS_IP=127.0.0.1 ROS_PORT
  unset ROS_HOSTNAME
  export ROS_HOME="$SELFVIEW_ROOT/build/ros_home"
  mkdir -p "$ROS_HOME"
}
