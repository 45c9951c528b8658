"""`equitac bench estimator --quick` runs the real train -> export -> onnxruntime path and reports both presets."""
import json

from equitac_sdk.cli import main


def test_quick_estimator_bench_reports_both_presets(tmp_path, capsys):
    out = tmp_path / "est.json"
    assert main(["bench", "estimator", "--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["results"]) == {"fast", "reference"}
    for r in data["results"].values():
        e = r["errors"]
        assert 0.0 <= e["mean_deg"] <= e["max_deg"] <= 90.0 and e["n"] == r["n_test_frames"] > 0
    printed = capsys.readouterr().out
    assert "yaw estimator on key" in printed and "reference" in printed
