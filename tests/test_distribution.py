"""The built distributions: `python -m build` + `twine check`, wheel contents, a complete sdist.

Built once per session without build isolation (this environment's setuptools),
so it needs no network.
"""
from __future__ import annotations

import hashlib
import subprocess
import sys
import tarfile
import zipfile
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    build = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(ROOT)],
                           capture_output=True, text=True, cwd=ROOT)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    wheel = next(out.glob("*.whl"))
    sdist = next(out.glob("*.tar.gz"))
    return build.stdout + build.stderr, wheel, sdist


def test_build_has_no_package_data_warnings_and_twine_accepts_it(dist):
    log, wheel, sdist = dist
    assert "would be ignored" not in log and "is absent from the `packages` configuration" not in log
    check = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", str(wheel), str(sdist)],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    assert check.stdout.count("PASSED") == 2, check.stdout


def test_wheel_ships_license_py_typed_and_every_file_once(dist):
    _, wheel, _ = dist
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        by_hash = defaultdict(list)
        for n in names:
            data = z.read(n)
            if len(data) > 1024:  # identical small files (empty __init__.py) are fine
                by_hash[hashlib.sha256(data).hexdigest()].append(n)
    assert "equitac_sdk/py.typed" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), [n for n in names if "dist-info" in n]
    duplicates = [v for v in by_hash.values() if len(v) > 1]
    assert not duplicates, duplicates
    for asset in ("bundle.json", "reconstructor.onnx", "estimator.onnx", "background.png", "demo_frames.npz"):
        assert f"equitac_sdk/assets/default_bundle/{asset}" in names
    assert "equitac_sdk/kinematics/urdf/ur5.urdf" in names
    assert not any(n.startswith(("tests/", "adapters/", "examples/")) for n in names)


def test_sdist_holds_what_the_tests_load(dist):
    _, _, sdist = dist
    with tarfile.open(sdist) as t:
        top = t.getnames()[0].split("/")[0]
        names = {n.split("/", 1)[1] for n in t.getnames() if "/" in n}
    for needed in ("LICENSE", "CHANGELOG.md", "README.md", "Makefile", "requirements/dev.txt", ".ci/run",
                   "tests/test_distribution.py", "tests/estimator_synthetic.py", "examples/lerobot_policy.py",
                   "docs/install_training.md", "tools/setup_train_env.sh", "tools/check_runtime_install.sh"):
        assert needed in names, f"{needed} missing from {top}"
    tracked = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT)
    if tracked.returncode == 0 and tracked.stdout.strip():  # in a git checkout: every tracked file ships
        missing = sorted(set(tracked.stdout.split()) - names - {".gitignore"})
        assert not missing, missing
