#!/usr/bin/env bash
# ctest example_installed: installs the plain-CMake build into a temporary
# prefix, builds examples/ against it (find_package(selfview)), renders a
# drift ramped over four on-line frames with the CLI and checks that the
# example measures every frame within 0.1 mm of the renderer's truth.
#   test/example_installed.sh BUILD_DIR SELFVIEW_CLI SOURCE_DIR
set -euo pipefail
build=$1 cli=$2 src=$3
work="$build/example_installed"
rm -rf "$work"
mkdir -p "$work"
prefix="$work/prefix"

cmake --install "$build" --prefix "$prefix" >"$work/install.log"
# The test bench is not part of the installed package.
for f in "$prefix"/lib*/libselfview_sim.* "$prefix"/lib*/libselfview_eval.* \
         "$prefix/include/selfview/sim" "$prefix/include/selfview/eval"; do
  if [ -e "$f" ]; then echo "installed but part of the test bench: $f" >&2; exit 1; fi
done

cmake -S "$src/examples" -B "$work/build" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release \
  $(command -v ccache >/dev/null && echo -DCMAKE_CXX_COMPILER_LAUNCHER=ccache) >"$work/configure.log"
cmake --build "$work/build" >"$work/build.log"

scenario="$src/config/scenarios/paper.yaml"
data="$work/data"
"$cli" export-config "$scenario" --out "$data" >/dev/null
"$cli" render "$scenario" --kind online --count 4 --case table2 --sequence --seed 5 --out "$data" >/dev/null
"$work/build/track_images" "$data/camera.yaml" "$data/gripper.yaml" "$data/hand_eye.yaml" \
  "$data"/online_000{0,1,2,3}.png | tee "$work/track.txt"

/usr/bin/python3 - "$work/track.txt" "$data" <<'PY'
import json, pathlib, sys
lines = [l for l in pathlib.Path(sys.argv[1]).read_text().splitlines() if " t_m=" in l]
assert len(lines) == 4, f"expected 4 frame lines, got {len(lines)}"
worst = 0.0
for i, line in enumerate(lines):
    assert "measured=1" in line, f"frame {i} not measured: {line}"
    t = [float(x) for x in line.split(" t_m=")[1].split(" #")[0].split()]
    truth = json.loads((pathlib.Path(sys.argv[2]) / f"online_000{i}.json").read_text())["cam_from_gripper"]
    err = sum((t[k] - truth[k][3]) ** 2 for k in range(3)) ** 0.5
    assert err < 1e-4, f"frame {i}: {err * 1e3:.4f} mm from the truth"
    worst = max(worst, err)
print(f"example: 4 frames measured, worst TCP-origin error {worst * 1e3:.4f} mm")
PY
