#!/usr/bin/python3
"""Tests of scripts/check-deps and of the install list scripts/lib.sh derives.

Each test works on a temporary copy of the tree, changes one thing and asks
whether the check names it. Run: /usr/bin/python3 test/deps/test_check_deps.py
"""
import importlib.machinery
import importlib.util
import io
import os
import re
import shutil
import subprocess
import tempfile
import unittest
from unittest import mock

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def load_check():
    path = os.path.join(ROOT, "scripts", "check-deps")
    loader = importlib.machinery.SourceFileLoader("check_deps", path)
    spec = importlib.util.spec_from_loader("check_deps", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


check_deps = load_check()
DPKG = check_deps.Dpkg()


def tracked_files():
    """The tree's files, less build outputs and version control."""
    skip = ("build", ".git", "demo_out")
    out = []
    for dp, dn, fn in os.walk(ROOT):
        rel = os.path.relpath(dp, ROOT)
        dn[:] = [d for d in dn if not (rel == "." and d in skip) and d != "__pycache__"]
        out += [os.path.normpath(os.path.join(rel, f)) for f in fn]
    return out


class CopyTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="selfview-deps-")
        for f in tracked_files():
            dst = os.path.join(cls.tmp, f)
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            shutil.copy2(os.path.join(ROOT, f), dst)
        cls.package_xml = open(os.path.join(cls.tmp, "package.xml"), encoding="utf-8").read()
        cls.rosdep_yaml = open(os.path.join(cls.tmp, "scripts", "rosdep.yaml"), encoding="utf-8").read()

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp)

    def tearDown(self):
        self.write("package.xml", self.package_xml)
        self.write("scripts/rosdep.yaml", self.rosdep_yaml)

    def write(self, rel, text):
        with open(os.path.join(self.tmp, rel), "w", encoding="utf-8") as f:
            f.write(text)

    def run_check(self):
        buf = io.StringIO()
        _, errors = check_deps.check(self.tmp, DPKG, out=buf)
        return errors

    def keys(self):
        return {k for _, k in re.findall(r"<([a-z_]*depend)>([^<]+)</\1>", check_deps.strip_xml_comments(self.package_xml))}


class TheTree(CopyTest):
    def test_every_use_is_declared(self):
        self.assertEqual(self.run_check(), [])

    def test_every_declared_key_is_mapped(self):
        _, mapping, _, errors = check_deps.read_declarations(self.tmp)
        self.assertEqual(errors, [])
        self.assertTrue(set(k for k in re.findall(r"<[a-z_]*depend>([^<]+)</", self.package_xml)) <= set(mapping))


class RemovingADeclaration(CopyTest):
    def test_each_removed_key_is_named(self):
        _, mapping, _, _ = check_deps.read_declarations(self.tmp)
        keys = re.findall(r"<([a-z_]*depend)>([^<]+)</\1>", check_deps.strip_xml_comments(self.package_xml))
        self.assertGreater(len(keys), 30)
        # What the code uses does not depend on package.xml (collect reads the code, launch files and
        # dpkg), so one collection serves every removal; the verdict is computed afresh for each.
        collected = check_deps.collect(self.tmp, DPKG)
        for tag, key in keys:
            with self.subTest(key=key), mock.patch.object(check_deps, "collect", lambda root, dpkg: collected):
                self.write("package.xml", re.sub(rf"\n\s*<{tag}>{re.escape(key)}</{tag}>", "", self.package_xml))
                errors = self.run_check()
                named = [e for e in errors for m in re.finditer(r"\(rosdep key ([^)]*) in scripts/rosdep\.yaml\)", e)
                         if key in m.group(1).split(", ")]
                self.assertTrue(named, f"removing {key} gave: {errors}")

    def test_the_message_names_file_module_and_package(self):
        # The python3 half of diagnostic_msgs, as a ROS user without it would see it.
        self.write("scripts/rosdep.yaml", self.rosdep_yaml.replace(
            "diagnostic_msgs: {debian: [libdiagnostic-msgs-dev, python3-diagnostic-msgs]}",
            "diagnostic_msgs: {debian: [libdiagnostic-msgs-dev]}"))
        errors = self.run_check()
        self.assertIn("test/rostest/test_topic_source.py", "\n".join(errors))
        self.assertTrue(any(re.search(r"test/rostest/test_topic_source\.py:\d+ imports diagnostic_msgs, from "
                                      r"python3-diagnostic-msgs, which package\.xml does not declare", e)
                            for e in errors), errors)


class NewUses(CopyTest):
    def setUp(self):
        self.saved = {}

    def tearDown(self):
        for rel, text in self.saved.items():
            self.write(rel, text)
        super().tearDown()

    def append(self, rel, text):
        path = os.path.join(self.tmp, rel)
        self.saved[rel] = open(path, encoding="utf-8").read()
        self.write(rel, self.saved[rel] + text)

    def test_a_command_no_package_provides(self):
        self.append("scripts/demo", "\nselfview-no-such-tool --version\n")
        self.assertTrue(any("scripts/demo" in e and "runs selfview-no-such-tool, which no installed" in e
                            for e in self.run_check()))

    def test_a_python_module_no_package_provides(self):
        self.append("scripts/demo_evaluator.py", "\nimport selfview_no_such_module\n")
        self.assertTrue(any("imports selfview_no_such_module, which no installed" in e for e in self.run_check()))

    def test_an_undeclared_system_header(self):
        # A header of an installed package that package.xml does not declare.
        self.append("src/io.cpp", "\n#include <zlib.h>\n")
        errors = self.run_check()
        self.assertTrue(any("src/io.cpp" in e and "<zlib.h>" in e for e in errors), errors)

    def test_an_undeclared_ros_package_in_a_launch_file(self):
        path = "launch/robot_example.launch"
        self.saved[path] = open(os.path.join(self.tmp, path), encoding="utf-8").read()
        self.write(path, self.saved[path].replace("</launch>", '  <node pkg="selfview_no_such_pkg" type="x" name="x"/>\n</launch>'))
        self.assertTrue(any("starts ROS package selfview_no_such_pkg" in e for e in self.run_check()))

    def test_an_undeclared_cmake_package(self):
        self.append("cmake/v4l2.cmake", "\nfind_package(SelfviewNoSuchPackage QUIET)\n")
        self.assertTrue(any("find_package(SelfviewNoSuchPackage), which no installed" in e for e in self.run_check()))


class Declarations(CopyTest):
    def test_an_unmapped_key_is_named(self):
        self.write("package.xml", self.package_xml.replace("<depend>eigen</depend>",
                                                           "<depend>eigen</depend>\n  <depend>selfview_unmapped</depend>"))
        self.assertTrue(any("selfview_unmapped, which scripts/rosdep.yaml maps to no Debian package" in e
                            for e in self.run_check()))

    def test_a_key_declared_twice(self):
        self.write("package.xml", self.package_xml.replace("<depend>eigen</depend>",
                                                           "<depend>eigen</depend>\n  <build_depend>eigen</build_depend>"))
        self.assertTrue(any("declares eigen again" in e for e in self.run_check()))

    def test_a_package_mapped_twice(self):
        self.write("scripts/rosdep.yaml", self.rosdep_yaml + "eigen_again: {debian: [libeigen3-dev]}\n")
        self.assertTrue(any("libeigen3-dev is mapped by eigen_again and by eigen" in e for e in self.run_check()))

    def test_a_declared_key_nothing_uses(self):
        self.write("package.xml", self.package_xml.replace("<depend>eigen</depend>",
                                                           "<depend>eigen</depend>\n  <depend>selfview_unused</depend>"))
        self.write("scripts/rosdep.yaml", self.rosdep_yaml + "selfview_unused: {debian: [zlib1g-dev]}\n")
        self.assertTrue(any("declares selfview_unused (zlib1g-dev), which nothing in the code uses" in e
                            for e in self.run_check()))


class InstallList(CopyTest):
    """scripts/lib.sh derives the Debian install list from package.xml alone."""

    def debs(self):
        return subprocess.run(["bash", "-c", 'source scripts/lib.sh; selfview_debs'], cwd=self.tmp,
                              capture_output=True, text=True)

    def test_the_list_is_the_map_of_the_declared_keys(self):
        r = self.debs()
        self.assertEqual(r.returncode, 0, r.stderr)
        _, mapping, _, _ = check_deps.read_declarations(self.tmp)
        want = sorted({d for k in self.keys() for d in mapping[k]})
        self.assertEqual(sorted(r.stdout.split()), want)

    def test_a_removed_key_leaves_the_list(self):
        self.write("package.xml", self.package_xml.replace("<exec_depend>rosbash</exec_depend>", ""))
        self.assertNotIn("rosbash", self.debs().stdout.split())

    def test_an_unmapped_key_stops_it_and_is_named(self):
        self.write("package.xml", self.package_xml.replace("<depend>eigen</depend>",
                                                           "<depend>eigen</depend>\n  <depend>selfview_unmapped</depend>"))
        r = self.debs()
        self.assertNotEqual(r.returncode, 0)
        self.assertIn('rosdep key "selfview_unmapped"', r.stderr)

    def test_an_optional_dependency_is_not_installed(self):
        # rviz (view:=true) is declared with a condition: not in the install list, yet check-deps accepts
        # the launch file that starts it; without the declaration it names the launch file.
        self.assertIn('condition="$SELFVIEW_VIEW == 1">rviz<', self.package_xml)
        self.assertNotIn("rviz", self.debs().stdout.split())
        self.assertEqual(self.run_check(), [])
        self.write("package.xml", re.sub(r"\n\s*<exec_depend condition=[^>]*>rviz</exec_depend>", "", self.package_xml))
        self.assertTrue(any("launch/view.launch" in e and "starts ROS package rviz" in e for e in self.run_check()))

    def test_the_readme_gives_the_install_line(self):
        line = subprocess.run([os.path.join(self.tmp, "scripts", "deps")], capture_output=True, text=True,
                              check=True).stdout.strip()
        readme = open(os.path.join(self.tmp, "README.md"), encoding="utf-8").read()
        self.assertTrue(line in readme, "README.md lacks the install line scripts/deps prints: " + line)


if __name__ == "__main__":
    result = unittest.main(verbosity=2, exit=False).result
    # A failed subtest or class fixture is one entry each: count the tests they belong to.
    bad_ids = {getattr(t, "test_case", t).id() for t, _ in result.failures + result.errors}
    bad_ids |= {t.id() for t in result.unexpectedSuccesses}
    bad = len(bad_ids)
    print(f"test_check_deps: {max(result.testsRun - bad, 0)} passed, {bad} failed")
    raise SystemExit(1 if bad or not result.testsRun else 0)
