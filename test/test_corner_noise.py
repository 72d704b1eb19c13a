#!/usr/bin/python3
"""scripts/dev/corner-noise on a per-trial record made here with known noise: each corner's scale
and the correlation between two corners come out as made, within their sampling error.

Run: /usr/bin/python3 test/test_corner_noise.py  (exits non-zero on a failure)
"""
import json
import os
import re
import subprocess
import sys
import tempfile
import unittest

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "scripts/dev/corner-noise")


def record(trials, seed):
    """Three corners with the extractor's covariance C each; "a" scatters 2 x C, "b" 1 x C with
    its v error -0.6 correlated with a's v, "c" 0.5 x C, independent; "c" is missed in one trial."""
    rng = np.random.default_rng(seed)
    C = np.array([[4e-4, 1e-4], [1e-4, 9e-4]])
    L = np.linalg.cholesky(C)
    per_trial = []
    for k in range(trials):
        za, zb, zc = rng.standard_normal(2), rng.standard_normal(2), rng.standard_normal(2)
        zb[1] = -0.6 * za[1] + 0.8 * zb[1]
        errs = {"a": 2.0 * L @ za + [0.01, 0.0], "b": L @ zb, "c": 0.5 * L @ zc}
        corners = [{"name": n, "err": [[e[0]], [e[1]]], "cov": C.tolist()} for n, e in errs.items()
                   if not (n == "c" and k == 0)]
        per_trial.append({"trial": k, "modes": [{"mode": "single-image", "corners": corners}]})
    return {"scenario": "made", "trials": trials, "seed": seed, "corner_noise_assumed": {"cov_scale": 1.0},
            "per_trial": per_trial}


def run(path, *args):
    return subprocess.run([sys.executable, SCRIPT, path, *args], capture_output=True, text=True)


class CornerNoise(unittest.TestCase):
    def test_scales_and_correlation_as_made(self):
        n = 400
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "offline.json")
            with open(path, "w") as f:
                json.dump(record(n, 7), f)
            r = run(path)
        self.assertEqual(r.returncode, 0, r.stderr)
        scale = {m[0]: (int(m[1]), float(m[2])) for m in re.findall(r"^\| (\w) \| (\d+) \| ([0-9.]+) \|", r.stdout, re.M)}
        self.assertEqual(set(scale), {"a", "b", "c"}, r.stdout)
        self.assertEqual(scale["c"][0], n - 1)
        tol = 3.0 / np.sqrt(2.0 * 2.0 * (n - 1))  # three sampling errors of a scale, relative
        for name, made in (("a", 2.0), ("b", 1.0), ("c", 0.5)):
            self.assertAlmostEqual(scale[name][1], made, delta=made * tol, msg=name)
        corr = re.findall(r"^\| (\w\.[uv]) \| (\w\.[uv]) \| ([-+][0-9.]+) \|", r.stdout, re.M)
        self.assertIn(("a.v", "b.v"), [(p, q) for p, q, _ in corr], r.stdout)
        rr = [float(x) for p, q, x in corr if (p, q) == ("a.v", "b.v")][0]
        self.assertAlmostEqual(rr, -0.6, delta=3.0 / np.sqrt(n))
        # Only what stands out of the sampling error: the independent pairs are not listed.
        self.assertLessEqual(len(corr), 2, r.stdout)

    def test_a_record_without_trials_is_refused_naming_the_file(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "plain.json")
            with open(path, "w") as f:
                json.dump({"mode": "offline", "trials": 3}, f)
            r = run(path)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn(path, r.stderr)
        self.assertIn("--per-trial", r.stderr)


if __name__ == "__main__":
    unittest.main()
