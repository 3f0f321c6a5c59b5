# The two commands of the README:
#   make suite   run the bundled scenario suite with every solver and write the reports (out/suite)
#   make test    lint, unit and numerics tests, the numerics tests again with every scenario number a few
#                ulp off (roundoff), the docs site (strict), and the CI accuracy gates (the `ci` scenarios)
# Both set up everything first (scripts/setup.sh): system libraries, .venv, dependencies.

PY := .venv/bin/python
ST := .venv/bin/statetime

.PHONY: setup suite test lint pytest roundoff docs gates verify slow clean

setup:
	@scripts/setup.sh

suite: setup
	$(ST) suite scenarios --out out/suite --jobs 2

lint: setup
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .
	$(PY) scripts/lint_imports.py

pytest: setup
	@scripts/setup.sh --browser
	$(PY) -m pytest -q

# The numerics tests with every number of every scenario's flight read 1-4 ulp off (statetime/scenario/parse.py:
# perturbed), as another CPU or BLAS would leave the last bits: no verdict may hang on them.
# (the references' tests pass so too, but the subset is kept under a minute: STATETIME_PERTURB_ULP=4 pytest)
ROUNDOFF_TESTS := tests/test_physics.py tests/test_aero.py tests/test_fem.py tests/test_dg.py tests/test_checks.py \
	tests/test_metrics.py tests/test_trajectory.py
roundoff: setup
	STATETIME_PERTURB_ULP=4 $(PY) -m pytest -q $(ROUNDOFF_TESTS)

gates: setup
	$(ST) suite scenarios --tag ci --out out/ci --jobs 2

docs: setup
	@scripts/docs.sh

test: lint pytest roundoff docs gates

verify: setup
	$(ST) verify --out out/verify

slow: setup
	$(PY) -m pytest -q -m slow

clean:
	rm -rf out .pytest_cache .ruff_cache
