"""`equitac bench unknown-object`: a small run of the protocol, its table and its JSON."""
import json

import pytest

pytest.importorskip("taxim")

from equitac_sdk.cli import main  # noqa: E402


def test_a_small_unknown_object_bench_refuses_the_other_object_and_keeps_its_own(tmp_path, capsys):
    out = tmp_path / "uo.json"
    rc = main(["bench", "unknown-object", "--objects", "key", "coin", "--test-frames", "4", "--json", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "refused % (rows: signature of" in text and "real GelSight Mini stick" in text
    data = json.loads(out.read_text())
    m = data["refusal_matrix"]
    assert m["key"]["key"] == 0.0 and m["coin"]["coin"] == 0.0
    assert m["key"]["coin"] == 1.0 and m["coin"]["key"] == 1.0
    real = data["real_gelsight_mini"]
    assert real["default_bundle_signature_on_stick"]["refusal"] == 1.0
    assert real["held_out_frame_turned_24x"]["false_refusal"] == 0.0
    assert real["layout_guard_on_held_out_turned_24x"]["false_refusal"] == 0.0  # the real stick's third frame


def test_the_press_depth_sweep_scores_own_and_other_objects_at_each_depth(tmp_path, capsys):
    out = tmp_path / "uo.json"
    rc = main(["bench", "unknown-object", "--objects", "key", "coin", "--test-frames", "2", "--real-data", "",
               "--depths", "0.8", "1.2", "--offsets-mm", "0", "--sweep-yaws", "1", "--json", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "press-depth sweep" in text
    sweep = json.loads(out.read_text())["depth_sweep"]
    assert sweep["depths_mm"] == [0.8, 1.2] and sweep["offsets_mm"] == [0.0]
    assert set(sweep["own_false_refusal"]["key"]) == {"0.8", "1.2"}
    assert all(0.0 <= v <= 1.0 for r in sweep["own_false_refusal"].values() for v in r.values())
    assert sweep["others_refused"] == {"key": 1.0, "coin": 1.0}  # the key and the coin never pass for each other


def test_the_layout_sweep_scores_signature_layout_and_both_and_the_unseen_objects(tmp_path, capsys):
    out = tmp_path / "uo.json"
    rc = main(["bench", "unknown-object", "--objects", "key", "coin", "--test-frames", "2", "--real-data", "",
               "--depths", "0.7", "1.1", "--offsets-mm", "0", "--sweep-yaws", "1", "--layout", "--unseen",
               "--layout-yaw-step-deg", "30", "--json", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "layout guard (min_similarity 0.75" in text and "unseen objects' sweep frames refused" in text
    layout = json.loads(out.read_text())["layout"]
    assert layout["min_similarity"] == 0.75 and layout["yaw_step_deg"] == 30.0 and "coin_small" in layout["unseen_objects"]
    for a in ("key", "coin"):
        row = layout["rows"][a]
        assert row["own_false_refusal"]["layout"] == 0.0  # its own frames, lighter and deeper, kept
        assert row["others_refused"]["both"] == 1.0  # the key and the coin never pass for each other
        assert set(row["unseen_refused_by_object"]) >= {"brush_slim", "key_short", "coin_small"}
        assert all(0.0 <= row[k][g] <= 1.0 for k in ("own_false_refusal", "others_refused", "unseen_refused")
                   for g in ("signature", "layout", "both"))
    assert main(["bench", "unknown-object", "--objects", "key", "--layout", "--real-data", ""]) == 1
    assert "expected --depths too" in capsys.readouterr().err
