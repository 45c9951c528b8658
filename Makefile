# The two set-up commands of the README. Each creates .venv on first use.
.PHONY: demo test venv check-runtime fuzz

venv:
	@tools/setup_venv.sh

demo: venv
	.venv/bin/equitac demo

test: venv
	.venv/bin/python -m pytest -q

# A fresh, runtime-only install (`pip install .`): no torch, numpy 2 + pin 4 from PyPI.
check-runtime:
	tools/check_runtime_install.sh

# The contract fuzz (issue 11): >= 20,000 generated cases, counts per class printed.
fuzz: venv
	EQUITAC_FUZZ_PROFILE=fuzz EQUITAC_FUZZ_JSON=$${EQUITAC_FUZZ_JSON:-out/fuzz.json} .venv/bin/python -m pytest -q -s -p no:cacheprovider tests/test_fuzz_contract.py
