"""Cross-check: the real-data calibration on a Taxim-rendered press (the SDK trains on Taxim frames)."""
import pytest

pytest.importorskip("taxim")
pytest.importorskip("jax")


def test_taxim_press_reads_like_a_real_one():
    """Taxim renders RGB from the same GelSight calibration: the real-data model must read its
    contact as the ball, and much worse with R and B swapped (the colour order is right)."""
    from equitac_sdk.calibration.taxim_crosscheck import crosscheck
    from equitac_sdk.reconstruction.onnx_reconstructor import default_reconstructor_path

    r = crosscheck(default_reconstructor_path(), presses=(((320, 240), 0.9),), render_hw_px=(240, 320))
    assert r["rgb"]["contact_mean_deg"] < 8.0
    assert r["bgr_swapped"]["contact_mean_deg"] > 15.0
