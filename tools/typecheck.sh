#!/usr/bin/env bash
# mypy (pydantic plugin, settings in pyproject.toml) on equitac_sdk as it is installed: the
# repository keeps adapters/ at the top level and installs it as equitac_sdk.adapters, which
# mypy cannot follow, so this checks a copy laid out like site-packages (.cache/typecheck).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-$root/.venv/bin/python}"
tree="$root/.cache/typecheck"
rm -rf "$tree"
mkdir -p "$tree"
cp -r "$root/equitac_sdk" "$tree/equitac_sdk"
rm -rf "$tree/equitac_sdk/assets"
cp -r "$root/adapters" "$tree/equitac_sdk/adapters"
find "$tree" -name __pycache__ -prune -exec rm -rf {} +
cd "$tree"
cp "$root/tools/typecheck_user_code.py" "$tree/user_code.py"
"$python" -m mypy --config-file "$root/pyproject.toml" --cache-dir "$root/.cache/mypy" equitac_sdk user_code.py "$@"
