"""fusionstereo new-plugin writes packages whose own tests pass as generated."""
import os
import subprocess
import sys

import pytest


@pytest.mark.parametrize("kind", ["cost", "segmenter", "condition", "equaliser"])
def test_generated_package_installs_and_passes_its_tests(tmp_path, kind):
    name = f"my-{kind}"
    out = subprocess.run([sys.executable, "-m", "fusionstereo.cli", "new-plugin", kind, name, "--dir", str(tmp_path)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    root = tmp_path / f"fusionstereo-{name}"
    assert {p.name for p in root.iterdir()} >= {"pyproject.toml", "README.md", "tests", f"fusionstereo_my_{kind}"}
    site = tmp_path / "site"
    out = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", str(site), str(root)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    env = dict(os.environ, PYTHONPATH=str(site))
    listed = subprocess.run([sys.executable, "-m", "fusionstereo.cli", "plugins", "--kind", kind], env=env,
                            capture_output=True, text=True)
    assert name in listed.stdout and f"fusionstereo-{name}" in listed.stdout
    tests = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(root / "tests")],
                           env=env, capture_output=True, text=True, cwd=tmp_path)
    assert tests.returncode == 0, tests.stdout + tests.stderr


def test_new_plugin_refuses_existing_folder_and_bad_names(tmp_path):
    run = lambda *a: subprocess.run([sys.executable, "-m", "fusionstereo.cli", "new-plugin", *a, "--dir", str(tmp_path)],
                                    capture_output=True, text=True)
    assert run("cost", "x").returncode == 0
    again = run("cost", "x")
    assert again.returncode == 2 and "exists; nothing written" in again.stderr
    assert "one of cost, segmenter, condition" in run("fuser", "y").stderr
    assert "lower-case letters" in run("cost", "Bad_Name").stderr
