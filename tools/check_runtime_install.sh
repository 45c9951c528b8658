#!/usr/bin/env bash
# Install the runtime alone into a fresh venv with plain `pip install .` and
# check that importing the SDK and running the ONNX stages never imports torch.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="${1:-$root/.venv-runtime}"
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet "$root"
cd /tmp
"$venv/bin/python" - <<'PY'
import sys
import equitac_sdk
assert "torch" not in sys.modules and "escnn" not in sys.modules, "runtime imported torch/escnn"
import numpy, pinocchio, onnxruntime, cv2, pydantic
print("runtime install ok:", "numpy", numpy.__version__, "| pin", pinocchio.__version__,
      "| onnxruntime", onnxruntime.__version__, "| opencv", cv2.__version__, "| pydantic", pydantic.__version__)
from equitac_sdk import TactileCorrector
corrector = TactileCorrector.from_bundle()
print("default bundle loaded:", type(corrector.reconstructor).__name__, type(corrector.estimator).__name__)
assert "torch" not in sys.modules and "escnn" not in sys.modules, "loading the bundle imported torch/escnn"
print("torch imported:", "torch" in sys.modules)
PY
# The whole pipeline (reconstruct -> estimate -> correct -> Pinocchio IK) on the runtime alone.
"$venv/bin/equitac" demo --source bundled --png ''
"$venv/bin/python" -c "import sys, equitac_sdk.cli.demo; assert 'torch' not in sys.modules"
