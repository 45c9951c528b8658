#!/usr/bin/env bash
# Build .venv-lerobot: Python 3.12 + lerobot 0.6.1 (ACT, Diffusion) + this SDK, for `make test-lerobot`.
# lerobot >= 0.5 needs Python >= 3.12 (not 3.11, the main .venv's). lerobot 0.6.1 pins torch < 2.12,
# so pip takes the CUDA build of torch 2.11 from PyPI (about 5.5 GB; it runs on the CPU too) and
# numpy 2.2; the SDK's runtime (pin 4, onnxruntime, opencv) sits beside it. First run: minutes.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
python="${PYTHON312:-/root/.pyenv/versions/3.12.1/bin/python}"
command -v "$python" >/dev/null 2>&1 || python="python3.12"
venv="${LEROBOT_VENV:-.venv-lerobot}"
stamp_src="$( (cat pyproject.toml; echo lerobot-0.6.1-dataset-training-viz-sim) | sha256sum | cut -c1-16)"
stamp="$venv/.equitac-lerobot-$stamp_src"
if [ -f "$stamp" ]; then
  exit 0
fi
echo "[setup-lerobot] creating $venv with $("$python" --version) and lerobot[diffusion]==0.6.1 + the SDK[sim] (first run: minutes, ~5.5 GB)"
[ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip >/dev/null 2>&1 || true
"$venv/bin/python" -m pip install --quiet "lerobot[dataset,diffusion,training,viz]==0.6.1" "pytest>=8" "hypothesis>=6"
# The SDK with the sim extra: the checks render contact frames with Taxim (real GelSight calibration).
"$venv/bin/python" -m pip install --quiet -e ".[sim]"
rm -f "$venv"/.equitac-lerobot-*
touch "$stamp"
echo "[setup-lerobot] $venv ready"
