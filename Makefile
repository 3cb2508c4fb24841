# Set-up and run. `make demo` and `make test` each create .venv when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow test-rss test-ray test-interop lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/rtaa check specs/adjacent_early.mission --summary
	$(BIN)/rtaa run specs/adjacent_early.mission --faults checkpoint_persistent --monitor rtaa -q

# The ci hypothesis profile: more examples per property than the default dev profile.
test: $(STAMP)
	RTAA_HYPOTHESIS_PROFILE=ci $(BIN)/python -m pytest -q -n 2

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

# The differential test against Intel's ad-rss: installs the optional extra first.
test-rss: $(STAMP)
	$(BIN)/python -m pip install -q -e '.[dev,rss]'
	$(BIN)/python -m pytest -q -rs -m rss tests/test_rss.py

# The Ray executor of `rtaa bench`: installs the optional extra first.
test-ray: $(STAMP)
	$(BIN)/python -m pip install -q -e '.[dev,ray]'
	$(BIN)/python -m pytest -q -rs -m ray tests/test_bench_campaign.py

# The differential test of `rtaa export --to stl` against RTAMT: installs the optional extra first.
test-interop: $(STAMP)
	$(BIN)/python -m pip install -q -e '.[dev,interop]'
	$(BIN)/python -m pytest -q -rs -s -m interop tests/test_stl_rtamt.py

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python bench/spec_pipeline.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
