# The two commands of the README: `make demo` (main job) and `make test` (the test suite).
# Both create .venv on first use (scripts/setup-venv.sh) and reuse it afterwards.
PY := .venv/bin/python
STAMP := .venv/.installed
PYTEST_ARGS ?=

.PHONY: demo test validate bench lint clean-venv

$(STAMP): pyproject.toml scripts/setup-venv.sh
	bash scripts/setup-venv.sh
	touch $(STAMP)

demo: $(STAMP)
	$(PY) demos/demo_infiernillo.py results

test: $(STAMP)
	$(PY) -m pytest -q -m "not validate" $(PYTEST_ARGS)

validate: $(STAMP)
	$(PY) -m pytest -q -m validate $(PYTEST_ARGS)

bench: $(STAMP)
	$(PY) -m dolfinx_meshfree.bench assembly

lint: $(STAMP)
	$(PY) -m ruff check dolfinx_meshfree tests demos

clean-venv:
	rm -rf .venv
