#!/usr/bin/env bash
# Build a training environment (torch + escnn + onnx + the SDK) in a fresh venv, on Python 3.11 or 3.12.
#
#   tools/setup_train_env.sh VENV [PACKAGE]
#
# PACKAGE: what to install, default this repository (a wheel path or `equitac-sdk==X` work too).
# Environment: PYTHON (interpreter for the venv, default python3); TORCH_INDEX_URL (optional: install
# torch==2.13.0 from this index first, e.g. https://download.pytorch.org/whl/cpu for the CPU build;
# without it pip takes PyPI's torch, which on Linux is the CUDA build, several GB, fine on a GPU box).
#
# Two steps because one pip install cannot do it: the [train] extra pins everything to wheels
# (numpy < 2 for lie-learn, pin < 3 to match), and escnn goes in with --no-deps, since its py3nj
# dependency has no wheel and needs a Fortran compiler (escnn uses it only for SO(3) tables).
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: tools/setup_train_env.sh VENV [PACKAGE]" >&2
  exit 2
fi
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="$1"
package="${2:-$root}"
python="${PYTHON:-python3}"
echo "[setup-train] $venv: $("$python" --version), $package[train] + escnn 1.0.11 (--no-deps)"
[ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
pip=("$venv/bin/python" -m pip install --quiet --disable-pip-version-check)
if [ -n "${TORCH_INDEX_URL:-}" ]; then
  "${pip[@]}" torch==2.13.0 --index-url "$TORCH_INDEX_URL"
fi
"${pip[@]}" --only-binary=:all: "$package[train]"
"${pip[@]}" --no-deps escnn==1.0.11
"$venv/bin/python" -W ignore -c "import escnn, torch, onnx, equitac_sdk; print('[setup-train] ready: equitac-sdk', equitac_sdk.__version__, '| torch', torch.__version__, '| escnn', escnn.__version__, '| onnx', onnx.__version__)"
