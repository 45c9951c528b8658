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


def test_quick_estimator_bench_reports_the_refinement_and_bias(tmp_path, capsys):
    out = tmp_path / "est.json"
    assert main(["bench", "estimator", "--quick", "--presets", "fast", "--refine", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["results"]) == {"fast", "fast+refine"}
    for r in data["results"].values():
        e = r["errors"]
        assert -90.0 <= e["bias_deg"] <= 90.0 and abs(e["bias_deg"]) <= e["mean_deg"] + 1e-9
    t = data["results"]["fast+refine"]["latency_ms"]
    assert t["refined_p50_ms"] > 0 and t["estimate_p50_ms"] > 0
    printed = capsys.readouterr().out
    assert "fast + refine" in printed and "bias" in printed
