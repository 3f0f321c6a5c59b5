# The two commands of the README:
#   make suite   run the bundled scenario suite with every solver and write the reports (out/suite)
#   make test    lint, unit and numerics tests, the docs site (strict), and the CI accuracy gates (the `ci` scenarios)
# Both set up everything first (scripts/setup.sh): system libraries, .venv, dependencies.

PY := .venv/bin/python
ST := .venv/bin/statetime

.PHONY: setup suite test lint pytest docs gates verify slow clean

setup:
	@scripts/setup.sh

suite: setup
	$(ST) suite scenarios --out out/suite --jobs 2

lint: setup
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .

pytest: setup
	@scripts/setup.sh --browser
	$(PY) -m pytest -q

gates: setup
	$(ST) suite scenarios --tag ci --out out/ci --jobs 2

docs: setup
	NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict --quiet
	@echo "docs: built out/site/index.html"

test: lint pytest docs gates

verify: setup
	$(ST) verify --out out/verify

slow: setup
	$(PY) -m pytest -q -m slow

clean:
	rm -rf out .pytest_cache .ruff_cache
