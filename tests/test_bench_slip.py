"""`equitac bench slip`: the quick run's JSON validates against its schema and re-prints; the protocol is data.

One in-process quick run (module fixture: the demo object, 4 frames, the shipped bundle's estimator;
seconds with a warm sim cache) feeds the tests that need it.
"""
import contextlib
import io
import json

import numpy as np
import pytest
from pydantic import ValidationError

pytest.importorskip("taxim")

from equitac_sdk.bench.slip.protocol import FULL_SLIP_PROTOCOL, QUICK_SLIP_PROTOCOL, SlipProtocol  # noqa: E402
from equitac_sdk.bench.slip.runner import slip_placements as placements  # noqa: E402
from equitac_sdk.bench.slip.schema import SCHEMA_VERSION, SlipReport  # noqa: E402
from equitac_sdk.cli import main  # noqa: E402
from equitac_sdk.errors import ConfigError  # noqa: E402
from equitac_sdk.sim.objects import TABLE_I_OBJECTS, TABLE_II_OBJECTS  # noqa: E402


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    d = tmp_path_factory.mktemp("slip")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["bench", "slip", "--quick", "--json", str(d / "r.json")])
    assert rc == 0
    text = (d / "r.json").read_text()
    return {"dir": d, "text": text, "report": SlipReport.model_validate_json(text), "stdout": out.getvalue()}


def test_quick_json_is_schema_valid_and_versioned(quick):
    r = quick["report"]
    assert r.schema_version == SCHEMA_VERSION and r.mode == "quick" and r.protocol == QUICK_SLIP_PROTOCOL
    assert list(r.objects) == list(QUICK_SLIP_PROTOCOL.objects)
    raw = json.loads(quick["text"])
    assert "environment" in raw and raw["environment"]["cpu_model"]
    for bad in ({"schema_version": SCHEMA_VERSION + 1}, {"unexpected": 1}):
        with pytest.raises(ValidationError):
            SlipReport.model_validate({**raw, **bad})


def test_quick_results_are_consistent(quick):
    for name, o in quick["report"].objects.items():
        assert o.n_frames == QUICK_SLIP_PROTOCOL.n_test_frames == len(o.frames)
        assert o.translation.n_directions == 2 * o.n_frames
        for f in o.frames:
            for ok, err in zip(f.observable, f.axis_error_mm):
                assert (err is None) == (not ok)  # an unobservable direction has no estimate, hence no error
            assert np.hypot(*f.true_shift_mm) <= QUICK_SLIP_PROTOCOL.max_shift_mm + 1e-9
        errors = [e for f in o.frames for e in f.axis_error_mm if e is not None]
        if errors:
            assert o.translation.error_mean_mm == pytest.approx(np.mean(errors))
        assert o.latency_ms.p50_ms > 0
    assert "slip, open loop (quick run)" in quick["stdout"]


def test_a_saved_run_re_prints_the_same_table(quick):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["bench", "slip", "--from-json", str(quick["dir"] / "r.json")]) == 0
    table = [line for line in quick["stdout"].splitlines() if line.startswith("  ")]
    assert table and all(line in out.getvalue() for line in table)


def test_the_full_protocol_covers_table_i_and_the_unseen_screws():
    assert set(FULL_SLIP_PROTOCOL.objects) == set(TABLE_I_OBJECTS) | set(TABLE_II_OBJECTS)
    assert FULL_SLIP_PROTOCOL.max_shift_mm == 3.0
    assert FULL_SLIP_PROTOCOL.trained_on("screw_test_2") == "screw_train"
    assert FULL_SLIP_PROTOCOL.trained_on("coin") == "coin"
    with pytest.raises(ConfigError):
        SlipProtocol(objects=("no_such_object",))
    with pytest.raises(ConfigError):
        SlipProtocol(objects=("key", "key"))


def test_slip_placements_are_deterministic_and_inside_the_disc():
    y1, s1 = placements(FULL_SLIP_PROTOCOL, "coin")
    y2, s2 = placements(FULL_SLIP_PROTOCOL, "coin")
    assert np.array_equal(y1, y2) and np.array_equal(s1, s2)
    assert np.all(np.hypot(s1[:, 0], s1[:, 1]) <= 3.0) and np.all(np.abs(y1) <= np.pi)
    assert not np.array_equal(s1, placements(FULL_SLIP_PROTOCOL, "key")[1])


def test_the_slip_page_runs_as_written():
    """docs/slip.md's first Python block, executed as written: the printed slip is the rendered one."""
    import math
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "slip.md").read_text()
    block = re.search(r"```python\n(.*?)```", page, re.S).group(1)
    out = io.StringIO()
    scope: dict = {}
    with contextlib.redirect_stdout(out):
        exec(compile(block, "docs/slip.md", "exec"), scope)
    slip = scope["slip"]
    assert slip.observable.all()
    np.testing.assert_allclose(slip.shift_sensor_mm, (1.2, -0.8), atol=0.05)
    assert abs(math.remainder(slip.in_hand_yaw_rad - 2.6, 2 * math.pi)) < 0.05
    assert "[" in out.getvalue()


def test_the_translation_mode_block_of_the_slip_page_runs_as_written():
    """docs/slip.md's second Python block (the translation mode), executed as written."""
    import re
    from pathlib import Path

    pytest.importorskip("taxim")
    page = (Path(__file__).resolve().parents[1] / "docs" / "slip.md").read_text()
    block = re.findall(r"```python\n(.*?)```", page, re.S)[1]
    scope: dict = {}
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(block, "docs/slip.md", "exec"), scope)
    result = scope["result"]
    assert result.applied and result.slip_status.value == "applied"
    np.testing.assert_allclose(result.shift_m, [0.0015, 0.0007], atol=5e-5)


def test_the_closed_loop_setting_registers_the_yaw_and_slips_on_an_annulus(tmp_path):
    """--pad-shift closed_loop --slips 2 6 --max-yaw-deg 60: the registered yaw beside the network's, per frame
    and per object, and every test slip on the annulus."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["bench", "slip", "--quick", "--pad-shift", "closed_loop", "--slips", "2", "6", "--max-yaw-deg", "60",
                   "--json", str(tmp_path / "r.json")])
    assert rc == 0
    r = SlipReport.model_validate_json((tmp_path / "r.json").read_text())
    assert r.protocol.pad_shift.yaw_window_deg > 0 and r.protocol.min_shift_mm == 2.0
    for o in r.objects.values():
        assert o.yaw.registered_error_mean_deg is not None and o.yaw.registered_error_p95_deg is not None
        for f in o.frames:
            assert f.registered_alpha_t_deg is not None
            assert 2.0 - 1e-9 <= np.hypot(*f.true_shift_mm) <= 6.0 + 1e-9
            assert abs(f.true_in_hand_yaw_deg) <= 60.0 + 1e-9
    assert "reg. yaw err" in out.getvalue() and "slips of 2-6 mm" in out.getvalue()


def test_bad_slip_bench_options_are_one_line_errors(capsys):
    # (the quick run's estimator is the bundle's: nothing would train on slid frames)
    for argv, says in ((["--slips", "3", "2"], "annulus"), (["--max-yaw-deg", "200"], "max-yaw-deg"),
                       (["--slid-training-frames", "3"], "nothing is trained")):
        assert main(["bench", "slip", "--quick", *argv]) == 1
        err = capsys.readouterr().err
        assert says in err and "Traceback" not in err
