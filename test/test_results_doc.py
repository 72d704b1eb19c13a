#!/usr/bin/python3
"""docs/results.md, README.md's results and bench/README.md's tables agree with the JSON in
docs/results/ (`scripts/dev/results --check`), and the check catches a figure edited by hand.

Run: /usr/bin/python3 test/test_results_doc.py  (stdlib only; exits non-zero on a failure)
"""
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = ["scripts/dev/results", "docs/results.md", "README.md", "bench/README.md", "config/online.yaml"]


def check(root):
    return subprocess.run([sys.executable, os.path.join(root, "scripts/dev/results"), "--check"],
                          capture_output=True, text=True)


class ResultsDoc(unittest.TestCase):
    def test_docs_match_the_json(self):
        r = check(ROOT)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)

    def test_an_edited_figure_is_caught(self):
        with tempfile.TemporaryDirectory() as tmp:
            for f in FILES:
                os.makedirs(os.path.dirname(os.path.join(tmp, f)), exist_ok=True)
                shutil.copy(os.path.join(ROOT, f), os.path.join(tmp, f))
            shutil.copytree(os.path.join(ROOT, "docs/results"), os.path.join(tmp, "docs/results"))
            self.assertEqual(check(tmp).returncode, 0)
            readme = os.path.join(tmp, "README.md")
            with open(readme) as f:
                lines = f.read().split("\n")
            rows = [i for i, ln in enumerate(lines) if ln.startswith("| ") and not ln.startswith("| figure")]
            self.assertTrue(rows, "README.md has no results table")
            lines[rows[0]] = lines[rows[0]].replace(" | ", " | 9", 1)
            with open(readme, "w") as f:
                f.write("\n".join(lines))
            r = check(tmp)
            self.assertNotEqual(r.returncode, 0, r.stdout)
            self.assertIn("README.md", r.stdout)


if __name__ == "__main__":
    unittest.main()
