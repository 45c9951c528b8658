#!/usr/bin/env bash
# Prove a training environment works: train the C8 estimator on a small frame set and time it.
#
#   tools/check_train_env.sh VENV [WORKDIR]
#
# The frames are the shipped default bundle's demo frames (Taxim-rendered from the real GelSight
# calibration) written as PNGs with their labels (alpha_t = -in-hand yaw, rad), run from WORKDIR
# (default: a fresh temporary folder, outside any repository).
set -euo pipefail
venv="$(cd "$1" && pwd)"
work="${2:-$(mktemp -d)}"
mkdir -p "$work"
cd "$work"
"$venv/bin/python" - <<'PY'
import json, shutil
from pathlib import Path
import cv2, numpy as np
from equitac_sdk.bundle import DEFAULT_BUNDLE
d = Path("frames"); d.mkdir(exist_ok=True)
data = np.load(DEFAULT_BUNDLE / "demo_frames.npz")
labels = {}
for i, (rgb, yaw) in enumerate(zip(data["frames"][:6], data["yaws_rad"][:6])):
    cv2.imwrite(str(d / f"frame{i}.png"), np.ascontiguousarray(rgb[..., ::-1]))
    labels[f"frame{i}.png"] = float(-yaw)
shutil.copyfile(DEFAULT_BUNDLE / "background.png", d / "background.png")
Path("labels.json").write_text(json.dumps(labels))
print(f"[check-train] {len(labels)} frames {rgb.shape[1]}x{rgb.shape[0]} px in {Path.cwd() / d}")
PY
start=$(date +%s.%N)
"$venv/bin/equitac" train-estimator --frames frames --labels labels.json --out estimator.onnx \
  --epochs 2 --steps-per-epoch 5 --batch-size 4 --reconstruct-hw 96 128
end=$(date +%s.%N)
"$venv/bin/python" -c "import onnxruntime as o; s = o.InferenceSession('estimator.onnx'); print('[check-train] estimator.onnx loads in onnxruntime:', [i.name for i in s.get_inputs()])"
echo "[check-train] equitac train-estimator took $(python3 -c "print(f'{$end - $start:.1f}')") s (wall, in $work)"
