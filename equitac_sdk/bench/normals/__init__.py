"""Calibration benchmarks (docs/normal_reconstruction.md): normal error on held-out presses
(`bench normals`) and contact-circle detection against the data packs' labels (`bench circles`)."""
