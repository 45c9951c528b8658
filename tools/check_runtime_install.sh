#!/usr/bin/env bash
# The runtime alone, as a user gets it: build the sdist, install it into a fresh venv (pip builds
# the wheel from the sdist; numpy 2 + pin 4 from PyPI, no torch / escnn / taxim), check that the SDK
# never imports torch, run the demo, then run the runtime tests from the sdist's own tree.
#
#   tools/check_runtime_install.sh [VENV]          default VENV: .venv-runtime
#   PYTHON=/root/.pyenv/versions/3.13.0/bin/python tools/check_runtime_install.sh .venv-runtime-3.13
#   RUNTIME_TESTS=0 ...                            install + demo only
#   SDIST=dist/equitac_sdk-X.tar.gz ...            use this sdist instead of building one
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-python3}"
venv="${1:-$root/.venv-runtime}"
case "$venv" in /*) ;; *) venv="$root/$venv" ;; esac
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
echo "[runtime] $("$python" --version) -> $venv"
rm -rf "$venv"
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip >/dev/null 2>&1 || true

# 1. The sdist: SDIST=path when given (CI builds it once for both Pythons), else built by the
#    development venv without isolation when it has `build`, else by an isolated build.
if [ -n "${SDIST:-}" ]; then
  mkdir -p "$work/dist"
  cp "$SDIST" "$work/dist/"
elif [ -x "$root/.venv/bin/python" ] && "$root/.venv/bin/python" -c "import build" 2>/dev/null; then
  "$root/.venv/bin/python" -m build --sdist --no-isolation --outdir "$work/dist" "$root" >"$work/build.log" 2>&1 \
    || { cat "$work/build.log"; exit 1; }
else
  "$python" -m venv "$work/builder"
  "$work/builder/bin/python" -m pip install --quiet build
  "$work/builder/bin/python" -m build --sdist --outdir "$work/dist" "$root" >"$work/build.log" 2>&1 \
    || { cat "$work/build.log"; exit 1; }
fi
tar -xzf "$work"/dist/*.tar.gz -C "$work"
src="$(echo "$work"/equitac_sdk-*/)"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "$src"

cd /tmp
"$venv/bin/python" - <<'PY'
import sys
import equitac_sdk
assert "torch" not in sys.modules and "escnn" not in sys.modules, "runtime imported torch/escnn"
import numpy, pinocchio, onnxruntime, cv2, pydantic
print("runtime install ok: equitac-sdk", equitac_sdk.__version__, "| Python", sys.version.split()[0], "| numpy",
      numpy.__version__, "| pin", pinocchio.__version__, "| onnxruntime", onnxruntime.__version__,
      "| opencv", cv2.__version__, "| pydantic", pydantic.__version__)
from equitac_sdk import TactileCorrector
corrector = TactileCorrector.from_bundle()
print("default bundle loaded:", type(corrector.reconstructor).__name__, type(corrector.estimator).__name__)
assert "torch" not in sys.modules and "escnn" not in sys.modules, "loading the bundle imported torch/escnn"
print("torch imported:", "torch" in sys.modules)
PY
# The whole pipeline (reconstruct -> estimate -> correct -> Pinocchio IK) on the runtime alone.
"$venv/bin/equitac" demo --source bundled --png ''
"$venv/bin/python" -c "import sys, equitac_sdk.cli.demo; assert 'torch' not in sys.modules"

# 2. The runtime tests, run from the sdist (so the sdist is complete), against the installed package.
if [ "${RUNTIME_TESTS:-1}" != "0" ]; then
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "pytest>=8" "hypothesis>=6"
  cd "$src"
  # Runtime-only test files; the two deselected tests need taxim's real GelSight recordings (sim extra).
  EQUITAC_RUNTIME_PYTHON="$venv/bin/python" "$venv/bin/pytest" -q -p no:cacheprovider \
    tests/test_chunk.py tests/test_geometry_se3.py tests/test_geometry_so2.py tests/test_residual.py \
    tests/test_vector_field.py tests/test_joint_space.py tests/test_baselines.py tests/test_corrector.py \
    tests/test_reconstruction_math.py tests/test_packaging.py tests/test_adapters_layout.py \
    tests/test_cli_without_extras.py tests/test_progress.py \
    tests/test_frame_memo.py \
    --deselect tests/test_corrector.py::test_low_confidence_is_refused_with_a_real_non_learned_estimator \
    --deselect tests/test_corrector.py::test_the_real_gelsight_background_frame_is_no_contact_bit_for_bit
fi
echo "[runtime] ok: $("$python" --version)"
