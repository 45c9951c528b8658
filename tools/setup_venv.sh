#!/usr/bin/env bash
# Create or update the project's virtual environment at .venv (idempotent).
# escnn goes in with --no-deps: its py3nj dependency has no wheel and needs a
# Fortran compiler, and escnn only uses it for SO(3) Clebsch-Gordan tables.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
python="${PYTHON:-python3}"
stamp_src="$(cat requirements/dev.txt pyproject.toml | sha256sum | cut -c1-16)"
stamp=".venv/.equitac-setup-$stamp_src"
if [ -f "$stamp" ]; then
  exit 0
fi
echo "[setup] creating/updating .venv (first run installs torch, escnn, pinocchio, taxim: a few minutes)"
[ -x .venv/bin/python ] || "$python" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip >/dev/null 2>&1 || true
.venv/bin/python -m pip install --quiet -r requirements/dev.txt
.venv/bin/python -m pip install --quiet --no-deps escnn==1.0.11
.venv/bin/python -m pip install --quiet --no-deps -e .
rm -f .venv/.equitac-setup-*
touch "$stamp"
echo "[setup] .venv ready"
