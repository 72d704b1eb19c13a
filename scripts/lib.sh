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
  python3-empy)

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
  ln -sfn "$SELFVIEW_ROOT" "$ws/src/selfview"
  (cd "$ws" && catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCMAKE_BUILD_TYPE=Release -j"$JOBS" "$@")
}
