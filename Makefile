# trialkit: `make demo` and `make test` are all a fresh clone needs (Python 3.11+ and apt).
# `make demo` installs the package alone (what the demo runs on); `make test` adds the test and Dask extras
# to the same .venv (ruff with the numpydoc docstring rules, mypy as configured in pyproject.toml, pytest).
# One stamp per install, named by pyproject.toml's hash: editing it reinstalls; `make test` after
# `make demo` installs the extras.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
HASH   := $(shell cat pyproject.toml | sha1sum | cut -c1-12)
BASE   := $(VENV)/.installed-base-$(HASH)
FULL   := $(VENV)/.installed-full-$(HASH)

.PHONY: venv demo test fuzz lint bench clean

$(BASE): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet -e .
	rm -f $(VENV)/.installed-*
	touch $(BASE)

$(FULL): $(BASE)
	$(PIP) install --quiet -e '.[test,dask]'
	rm -f $(VENV)/.installed-full-*
	touch $(FULL)

venv: $(FULL)

demo: $(BASE)
	$(VENV)/bin/trialkit demo --out demo-out

lint: $(FULL)
	$(VENV)/bin/ruff check trialkit sim tests benchmarks datasets

test: $(FULL) lint
	$(VENV)/bin/mypy
	$(PY) -m pytest -q

# the command-line fuzz harness and the readers' property tests, with new random inputs (make test's are fixed)
fuzz: $(FULL)
	HYPOTHESIS_PROFILE=explore TRIALKIT_FUZZ_EXAMPLES=500 $(PY) -m pytest -q tests/test_cli_fuzz.py tests/test_io_*.py

bench: $(FULL)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) demo-out .pytest_cache
