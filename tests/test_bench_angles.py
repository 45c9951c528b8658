"""`equitac bench angles`: the quick run's JSON validates, its tables have the paper's shape, errors are sane.

One in-process quick run (module fixture, ~15 s with a warm sim cache) feeds most tests; the
metric, the protocol checks and the schema page are tested without it.
"""
import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pydantic import ValidationError

pytest.importorskip("taxim")
pytest.importorskip("escnn")

from equitac_sdk.bench.metrics import (angle_errors_deg, error_summary, signed_angle_errors_deg,  # noqa: E402
                                             true_alpha_t_rad)
from equitac_sdk.bench.angles.paper import PAPER_TABLE_I_DEG, PAPER_TABLE_II_DEG  # noqa: E402
from equitac_sdk.bench.angles.protocol import (FULL_PROTOCOL, QUICK_PROTOCOL, VARIANTS, AngleProtocol,  # noqa: E402
                                              TrainSchedule)
from equitac_sdk.bench.angles.runner import evaluation_plan  # noqa: E402
from equitac_sdk.bench.angles.schema import SCHEMA_VERSION, AnglesReport, schema_markdown  # noqa: E402
from equitac_sdk.cli import main  # noqa: E402
from equitac_sdk.errors import InputError  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    d = tmp_path_factory.mktemp("angles")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["bench", "angles", "--quick", "--json", str(d / "r.json"), "--out-dir", str(d / "plots"),
                   "--models-dir", str(d / "models")])
    assert rc == 0
    text = (d / "r.json").read_text()
    return {"dir": d, "text": text, "report": AnglesReport.model_validate_json(text), "stdout": out.getvalue()}


# -- the quick run ------------------------------------------------------------------------
def test_quick_json_validates_and_is_versioned(quick):
    r = quick["report"]
    assert r.schema_version == SCHEMA_VERSION and r.mode == "quick"
    assert r.protocol == QUICK_PROTOCOL
    raw = json.loads(quick["text"])
    raw["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(ValidationError):
        AnglesReport.model_validate(raw)
    raw = json.loads(quick["text"])
    raw["unexpected"] = 1
    with pytest.raises(ValidationError):
        AnglesReport.model_validate(raw)


def test_tables_have_the_papers_shape_and_numbers(quick):
    r = quick["report"]
    t1, t2 = r.table_i, r.table_ii
    assert t1.objects == list(QUICK_PROTOCOL.table_i_objects) and t1.column_labels == ["Screw"]
    assert [row.variant for row in t1.rows] == list(QUICK_PROTOCOL.table_i_variants)
    assert t2.objects == list(QUICK_PROTOCOL.table_ii_objects)
    assert t2.column_labels == ["Training", "Test 1", "Test 2", "Test 3", "Test 4"]
    assert [row.variant for row in t2.rows] == list(QUICK_PROTOCOL.table_ii_variants)
    for row in t1.rows:
        key = VARIANTS[row.variant].paper_row
        expect = PAPER_TABLE_I_DEG[key]["screw_train"] if key else None
        assert row.paper_values_deg["screw_train"] == expect
        assert row.values_deg["screw_train"] == r.variants[row.variant].objects["screw_train"].errors.mean_deg
        assert row.mean_deg == pytest.approx(np.mean(list(row.values_deg.values())))
    full = next(row for row in t2.rows if row.variant == "full_fast")
    assert full.paper_values_deg == PAPER_TABLE_II_DEG
    # printed side by side: sim (paper)
    out = quick["stdout"]
    assert "Table I" in out and "Table II" in out
    assert f"{full.values_deg['screw_test_2']:.1f} (5.3)" in out
    assert "(23.8)" in out  # the no-normal-map row carries the paper's screw figure


def test_errors_are_finite_in_range_and_match_their_statistics(quick):
    r = quick["report"]
    for name, v in r.variants.items():
        assert v.n_test_frames == QUICK_PROTOCOL.n_test_frames_for(name)
        assert v.latency_ms.p50_ms > 0
        for obj, res in v.objects.items():
            e = np.asarray(res.error_deg)
            assert e.shape == (v.n_test_frames,) and np.all(np.isfinite(e))
            assert np.all((e >= 0) & (e <= 90))
            assert res.errors.mean_deg == pytest.approx(e.mean())
            assert res.errors.p95_deg == pytest.approx(np.percentile(e, 95))
            recomputed = angle_errors_deg(np.radians(res.predicted_alpha_t_deg), np.radians(res.true_in_hand_yaw_deg))
            np.testing.assert_allclose(recomputed, e, atol=1e-9)
            signed = signed_angle_errors_deg(np.radians(res.predicted_alpha_t_deg),
                                             np.radians(res.true_in_hand_yaw_deg))
            assert res.errors.bias_deg == pytest.approx(signed.mean())


def test_every_variant_sees_the_same_test_orientations(quick):
    r = quick["report"]
    for obj in r.table_ii.objects:
        yaws = [v.objects[obj].true_in_hand_yaw_deg for v in r.variants.values() if obj in v.objects]
        longest = max(yaws, key=len)
        assert len(yaws) >= 2
        for y in yaws:
            assert y == longest[:len(y)]
    assert r.variants["registration"].objects["screw_test_1"].trained_on == "screw_train"


def test_each_ablation_is_the_model_it_claims(quick):
    from equitac_sdk.estimation import OnnxYawEstimator

    r = quick["report"]
    for name, v in r.variants.items():
        if v.spec.kind != "learned":
            assert v.training == {}
            continue
        for rec in v.training.values():
            meta = OnnxYawEstimator(quick["dir"] / "models" / rec.model_file).metadata
            assert meta["variant"] == v.spec.network and meta["augment"] == v.spec.augment
            assert meta["input_kind"] == ("rgb" if v.spec.input == "rgb" else "normals")
            assert meta["input_px"] == v.architecture.input_px
            assert meta["training_object"] == rec.object


def test_the_refined_row_evaluates_full_fasts_model_through_the_refinement(quick):
    from equitac_sdk.bench.angles.protocol import VariantSpec

    r = quick["report"]
    plain, refined = r.variants["full_fast"], r.variants["full_fast_refined"]
    assert refined.training == {} and refined.spec.refine and refined.spec.model_of == "full_fast"
    assert refined.architecture == plain.architecture and set(refined.objects) == set(plain.objects)
    # the same model, a different estimate: the refinement moved at least one answer
    moved = [a != b for o in plain.objects for a, b in zip(plain.objects[o].predicted_alpha_t_deg,
                                                            refined.objects[o].predicted_alpha_t_deg)]
    assert any(moved)
    with pytest.raises(ValidationError, match="model_of needs a learned variant"):
        VariantSpec(name="x", label="x", kind="baseline", input="reconstructed_normals", baseline="registration",
                    model_of="full_fast")


def test_a_saved_run_is_reprinted_from_its_json(quick, tmp_path):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["bench", "angles", "--from-json", str(quick["dir"] / "r.json"), "--no-plots",
                     "--json", str(tmp_path / "again.json")]) == 0
    printed = quick["stdout"]
    table_ii = printed[printed.index("\nTable II:"):printed.index("\nPer object")]
    assert table_ii in out.getvalue()
    again = AnglesReport.model_validate_json((tmp_path / "again.json").read_text())
    assert again.variants == quick["report"].variants
    err = io.StringIO()
    with contextlib.redirect_stderr(err):  # the CLI turns a typed error into one line and exit status 1
        assert main(["bench", "angles", "--from-json", str(tmp_path / "missing.json")]) == 1
    assert "does not exist" in err.getvalue() and "Traceback" not in err.getvalue()


def test_the_shift_column_is_the_models_yaw_on_the_same_yaws_slid_on_the_pad(quick, tmp_path):
    """Issue 23: every object of the shift variant's rows, the test yaws re-rendered slid within shift_max_mm,
    errors that match their per-frame values, and the column re-printed from the JSON."""
    r = quick["report"]
    c = r.shift_column
    assert c is not None and c.variant == QUICK_PROTOCOL.shift_variant and c.max_shift_mm == QUICK_PROTOCOL.shift_max_mm
    variant = r.variants[c.variant]
    assert set(c.rows) == set(variant.objects)
    for name, row in c.rows.items():
        assert row.n == len(row.slid_error_deg) == len(row.registered_error_deg) == len(row.true_shift_mm)
        assert row.slid_mean_deg == pytest.approx(np.mean(row.slid_error_deg))
        assert row.registered_mean_deg == pytest.approx(np.mean(row.registered_error_deg))
        assert row.in_place_mean_deg == variant.objects[name].errors.mean_deg
        assert all(np.hypot(*s) <= c.max_shift_mm + 1e-9 for s in row.true_shift_mm)
        assert any(np.hypot(*s) > 0.5 for s in row.true_shift_mm)  # slid, not the in-place set again
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["bench", "angles", "--from-json", str(quick["dir"] / "r.json"), "--no-plots"]) == 0
    column = quick["stdout"][quick["stdout"].index("\nShift column:"):]
    assert column.strip().splitlines()[0] in out.getvalue()


def test_figures_are_written(quick):
    plots = quick["report"].plots
    assert {Path(p).name for p in plots} == {"angles_error_vs_yaw.png", "angles_qualitative.png",
                                             "angles_table_i.png", "angles_inputs.png"}
    for p in plots:
        assert Path(p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and Path(p).stat().st_size > 5000


# -- pieces, without a run ----------------------------------------------------------------
def test_angle_error_is_pi_periodic_and_bounded():
    theta = np.radians([0.0, 30.0, 89.0, -60.0, 10.0])
    exact = true_alpha_t_rad(theta)
    np.testing.assert_allclose(angle_errors_deg(exact, theta), 0.0, atol=1e-9)
    np.testing.assert_allclose(angle_errors_deg(exact + np.pi, theta), 0.0, atol=1e-9)  # double angle: same answer
    # theta = 89 deg needs alpha_t = -89 deg; predicting +89 deg is 2 deg away across the wrap
    assert angle_errors_deg(np.radians([89.0]), np.radians([89.0]))[0] == pytest.approx(2.0)
    # the sign matters: predicting +theta instead of -theta is a 2 theta error
    assert angle_errors_deg(np.radians([30.0]), np.radians([30.0]))[0] == pytest.approx(60.0)
    e = angle_errors_deg(np.random.default_rng(0).uniform(-5, 5, 500), np.random.default_rng(1).uniform(-5, 5, 500))
    assert e.min() >= 0 and e.max() <= 90
    s = error_summary([1.0, 2.0, 3.0, 10.0])
    assert s["n"] == 4 and s["mean_deg"] == 4.0 and s["median_deg"] == 2.5 and s["max_deg"] == 10.0
    with pytest.raises(InputError, match="one prediction per test frame"):
        angle_errors_deg([0.0, 1.0], [0.0])
    with pytest.raises(InputError, match="n >= 1"):
        error_summary([])


@given(truth_deg=st.floats(-89.0, 89.0), offset_deg=st.floats(-0.89, 0.89), noise_seed=st.integers(0, 2 ** 31 - 1))
@settings(max_examples=60, deadline=None)
def test_bias_is_the_mean_signed_error_and_survives_the_wrap(truth_deg, offset_deg, noise_seed):
    # a constant offset of the estimate shows up as bias_deg (the absolute mean cannot tell its sign),
    # also for yaws near +-90 deg where the prediction wraps to the other end of [-90, 90)
    rng = np.random.default_rng(noise_seed)
    theta = np.radians(truth_deg + rng.uniform(-1.0, 1.0, 50))
    noise = rng.normal(0.0, 0.05, 50)
    noise -= noise.mean()
    pred = true_alpha_t_rad(theta) + np.radians(offset_deg + noise)
    pred = np.where(pred >= np.pi / 2, pred - np.pi, pred)  # as wrap_to_half_pi would hand it out
    signed = signed_angle_errors_deg(pred, theta)
    assert np.all((signed >= -90) & (signed < 90))
    np.testing.assert_allclose(np.abs(signed), angle_errors_deg(pred, theta), atol=1e-12)
    s = error_summary(np.abs(signed), signed)
    assert s["bias_deg"] == pytest.approx(offset_deg, abs=1e-9)
    assert s["mean_deg"] >= abs(s["bias_deg"]) - 1e-12
    assert signed_angle_errors_deg(pred, theta + np.pi).mean() == pytest.approx(offset_deg, abs=1e-9)  # pi-periodic


def test_bias_sign_and_summary_checks():
    # predicting alpha_t = +1 deg where the truth is 0 is a +1 deg (counter-clockwise) error
    assert signed_angle_errors_deg(np.radians([1.0]), np.radians([0.0]))[0] == pytest.approx(1.0)
    assert signed_angle_errors_deg(np.radians([-89.5]), np.radians([-89.0]))[0] == pytest.approx(1.5)  # across the wrap
    assert "bias_deg" not in error_summary([1.0, 2.0])
    assert error_summary([1.0, 2.0], [-1.0, 2.0])["bias_deg"] == pytest.approx(0.5)
    with pytest.raises(InputError, match="one signed error"):
        error_summary([1.0, 2.0], [1.0])
    with pytest.raises(InputError, match="differ from the absolute"):
        error_summary([1.0, 2.0], [1.0, 3.0])


def test_protocol_rejects_inconsistent_settings():
    base = QUICK_PROTOCOL.model_dump()
    with pytest.raises(ValidationError, match="not in the sim registry"):
        AngleProtocol(**{**base, "table_i_objects": ("spoon",)})
    with pytest.raises(ValidationError, match="variant 'fancy' is unknown"):
        AngleProtocol(**{**base, "table_ii_variants": ("fancy",)})
    with pytest.raises(ValidationError, match="expected a subset of the test frames"):
        AngleProtocol(**{**base, "reference_n_test_frames": base["n_test_frames"] + 1})
    assert TrainSchedule(epochs=2, steps_per_epoch=3, batch_size=4).samples == 24


def test_full_protocol_is_the_papers():
    p = FULL_PROTOCOL
    assert p.table_i_objects == ("brush", "coin", "key", "screw_train")
    assert p.table_ii_objects == ("screw_train", "screw_test_1", "screw_test_2", "screw_test_3", "screw_test_4")
    assert p.n_test_frames == 100 and p.n_test_frames_for("full_fast") == 100
    assert p.fast_architecture is None and p.reference_architecture is None  # the real presets
    plan = evaluation_plan(p, "full_fast")  # Table I per object, and Table II from the training screw
    assert plan == {"brush": ["brush"], "coin": ["coin"], "key": ["key"], "screw_train": list(p.table_ii_objects)}
    assert evaluation_plan(p, "no_normal_map") == {o: [o] for o in p.table_i_objects}


def test_schema_page_is_generated_from_the_models():
    page = (REPO / "docs" / "angles_schema.md").read_text()
    assert page == schema_markdown(), "regenerate: python -m equitac_sdk.bench.angles.schema > docs/angles_schema.md"
    assert f"`schema_version` = **{SCHEMA_VERSION}**" in page


def test_fast_schedule_default_is_the_estimators_own():
    from equitac_sdk.bench.angles.protocol import FULL_PROTOCOL
    from equitac_sdk.bench.angles.command import default_fast_schedule
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig

    d, s = EstimatorTrainConfig(), default_fast_schedule()
    assert (s.epochs, s.steps_per_epoch, s.batch_size, s.lr) == (d.epochs, d.steps_per_epoch, d.batch_size, d.lr)
    # the tables' shared schedule is a different one, with its rate pinned
    f = FULL_PROTOCOL.fast_schedule
    assert (f.epochs, f.steps_per_epoch, f.batch_size, f.lr) == (10, 20, 16, 3e-3)
