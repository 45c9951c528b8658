# The two set-up commands of the README. Each creates .venv on first use.
.PHONY: demo test venv check-runtime

venv:
	@tools/setup_venv.sh

demo: venv
	.venv/bin/equitac demo

test: venv
	.venv/bin/python -m pytest -q

# A fresh, runtime-only install (`pip install .`): no torch, numpy 2 + pin 4 from PyPI.
check-runtime:
	tools/check_runtime_install.sh
