# The two set-up commands of the README. Each creates .venv on first use.
.PHONY: demo test venv check-runtime fuzz typecheck mypy test-lerobot dist imports

PY312 ?= /root/.pyenv/versions/3.12.1/bin/python

venv:
	@tools/setup_venv.sh

demo: venv
	.venv/bin/equitac demo

test: venv
	.venv/bin/python -m pytest -q

# The import graph: fails on any cycle between the package's modules (lazy imports included).
imports:
	python3 tools/import_graph.py --packages

# mypy (pydantic plugin) on the package, configured in pyproject.toml.
typecheck: venv
	tools/typecheck.sh
mypy: typecheck

# A fresh, runtime-only install from the sdist: no torch, numpy 2 + pin 4 from PyPI, runtime tests.
# PYTHON=/root/.pyenv/versions/3.13.0/bin/python make check-runtime for another interpreter.
check-runtime: venv
	tools/check_runtime_install.sh

# The contract fuzz (issue 11): >= 20,000 generated cases, counts per class printed.
fuzz: venv
	EQUITAC_FUZZ_PROFILE=fuzz EQUITAC_FUZZ_JSON=$${EQUITAC_FUZZ_JSON:-out/fuzz.json} .venv/bin/python -m pytest -q -s -p no:cacheprovider tests/test_fuzz_contract.py

# Real lerobot 0.6.1 ACT and Diffusion policies (Python 3.12; builds .venv-lerobot, ~5.5 GB, minutes).
test-lerobot:
	PYTHON312=$(PY312) tools/setup_lerobot_venv.sh
	.venv-lerobot/bin/python -m pytest -q -p no:cacheprovider -rA tests/test_adapters_lerobot.py tests/test_lerobot_closed_loop.py

# Wheel + sdist in dist/, checked by twine.
dist: venv
	rm -rf dist
	.venv/bin/python -m build --no-isolation --outdir dist .
	.venv/bin/python -m twine check --strict dist/*
