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
