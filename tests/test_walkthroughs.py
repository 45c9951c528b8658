"""The walk-throughs run: docs/train_new_object.md and docs/gelsight_mini.md, block by block, as written.

Each page's fenced `bash` and `python` blocks run in order in one fresh folder
(bash blocks with `bash -e`, python blocks as scripts, with the venv's
`equitac` and `python` first on PATH), the simulated sensor (taxim_sim) or
the replay sensor standing in for the camera. A `text` block right after a
block is what that block printed: every line of it (numbers, signs and hex
digits aside; "..." lines skipped) must appear in the block's output, in
order. So a page whose commands, options or output drift from the CLI fails
here. The one change to a page is the one the page itself states: the quick
training schedule it names is added to `equitac train-estimator`.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="the walk-throughs train an estimator (train extra)")
pytest.importorskip("escnn", reason="the walk-throughs train an estimator (train extra)")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```\s*$", re.M | re.S)
QUICK = re.compile(r"adds the quick schedule\s+`([^`]+)`\s+to\s+`equitac train-estimator`")
NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d+)?(?:e[+-]?\d+)?|[0-9a-f]{12,})")
TRAIN = "equitac train-estimator"

pytestmark = pytest.mark.slow


def page_blocks(page: Path) -> list[tuple[str, str, str | None]]:
    """[(language, code, the text block printed right after it or None)] of a page's bash/python blocks."""
    found = [(m.group(1), m.group(2)) for m in FENCE.finditer(page.read_text())]
    out = []
    for i, (lang, code) in enumerate(found):
        if lang in ("bash", "python"):
            printed = found[i + 1][1] if i + 1 < len(found) and found[i + 1][0] == "text" else None
            out.append((lang, code, printed))
    return out


def quick_schedule(page: Path) -> str | None:
    """The flags the page says its test adds to `equitac train-estimator`, if it says so."""
    m = QUICK.search(" ".join(page.read_text().split()))
    return m.group(1) if m else None


def _normalised(line: str) -> str:
    return " ".join(NUMBER.sub("#", line).split())


def assert_printed(expected: str, output: str, where: str) -> None:
    """Every line of `expected` (normalised) appears in `output`, in the same order."""
    lines = [_normalised(line) for line in output.splitlines()]
    pos = 0
    for want in expected.splitlines():
        if not want.strip() or want.strip() == "...":
            continue
        key = _normalised(want)
        try:
            pos = lines.index(key, pos) + 1
        except ValueError:
            raise AssertionError(f"{where}: the page shows\n  {want}\nbut the block printed (normalised):\n"
                                 + "\n".join(lines)) from None


def run_page(page: Path, workdir: Path, timeout_s: float = 600.0) -> list[tuple[str, str, str]]:
    """Run every bash/python block of `page` in `workdir`; returns [(language, code, output)]."""
    quick = quick_schedule(page)
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1",
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    results = []
    for k, (lang, code, printed) in enumerate(page_blocks(page)):
        if lang == "bash" and quick and TRAIN in code:
            code = code.replace(TRAIN, f"{TRAIN} {quick}")
        if lang == "bash":
            argv = ["bash", "-e", "-o", "pipefail", "-c", code]
        else:
            script = workdir / f".block_{k:02d}.py"
            script.write_text(code)
            argv = [sys.executable, str(script)]
        t0 = time.perf_counter()
        proc = subprocess.run(argv, cwd=workdir, env=env, capture_output=True, text=True, timeout=timeout_s)
        output = proc.stdout + proc.stderr
        where = f"{page.name} block {k + 1} ({lang}, {time.perf_counter() - t0:.1f} s)"
        assert proc.returncode == 0, f"{where} failed (exit {proc.returncode}):\n{code}\n--- output ---\n{output[-4000:]}"
        if printed is not None:
            assert_printed(printed, output, where)
        results.append((lang, code, output))
    return results


def test_the_page_parser_finds_blocks_outputs_and_the_quick_schedule():
    page = DOCS / "train_new_object.md"
    blocks = page_blocks(page)
    assert [lang for lang, _, _ in blocks].count("bash") >= 2 and any(TRAIN in c for _, c, _ in blocks)
    assert quick_schedule(page) == "--epochs 3 --steps-per-epoch 20"
    assert_printed("epoch 1/3  loss 0.6734\n...\nwrote x.onnx", "epoch 1/3 loss 0.1\nother\nwrote x.onnx", "t")
    with pytest.raises(AssertionError, match="the page shows"):
        assert_printed("applied, alpha_t +1.0 deg", "no_contact, alpha_t - deg", "t")


def test_train_new_object_runs_as_written(tmp_path):
    """Sim sensor -> background + 5 PNG frames -> train-estimator (quick) -> bundle -> the corrector follows turns."""
    results = run_page(DOCS / "train_new_object.md", tmp_path)
    assert (tmp_path / "frames_my_object" / "background.png").is_file()
    assert (tmp_path / "my_object.onnx").is_file() and (tmp_path / "my_bundle" / "bundle.json").is_file()
    turns = re.findall(r"in-hand yaw ([+-]\d+) deg: (\w+), alpha_t ([+-]\d+\.\d) deg", results[-1][2])
    assert len(turns) == 4, results[-1][2]
    for theta, status, alpha_t in turns:  # alpha_t = -theta: the turn that undoes the in-hand yaw
        assert status == "applied" and abs(float(alpha_t) + float(theta)) < 5.0, turns


def test_gelsight_mini_runs_as_written(tmp_path):
    """gs_sdk import -> capture (replay) -> train-estimator -> bundle -> live video, from the repository root."""
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "data").symlink_to(ROOT / "tests" / "data")  # the page runs from the repository root
    (tmp_path / "docs" / "img").mkdir(parents=True)                     # where it writes its figure
    run_page(DOCS / "gelsight_mini.md", tmp_path)
    import cv2

    data = ROOT / "tests" / "data" / "gelsight_mini"
    for written, recorded in (("background.png", "background.png"), ("frame_000.png", "000000.png"),
                              ("frame_001.png", "000003.png")):  # what the page says the captures wrote
        assert (cv2.imread(str(tmp_path / "canon" / written)) == cv2.imread(str(data / recorded))).all(), written
    assert (tmp_path / "stick_bundle" / "bundle.json").is_file() and (tmp_path / "live.mp4").stat().st_size > 0
