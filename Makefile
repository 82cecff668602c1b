# The two commands of the README: `make demo` (main job) and `make test` (the test suite).
# Both create .venv on first use (scripts/setup-venv.sh) and reuse it afterwards.
PY := .venv/bin/python
STAMP := .venv/.installed
PYTEST_ARGS ?=

.PHONY: demo test validate bench lint mutate clean-venv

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

# Mutation testing of the Hujeux kernel (dev only, not run by CI): cosmic-ray (the `dev`
# extra of pyproject.toml) in its own venv .venv-mutate; the mutants run the tests with .venv.
# MUTATE_SAMPLE mutants (seeded, MUTATE_SEED) out of ~3400 (15 s each on an idle
# core: recompile + tests; 70 s measured on a loaded 2-core machine); 0 runs them all.
# cosmic-ray rewrites the kernel in place while it runs: do not edit it meanwhile.
MUT := .venv-mutate/bin
MUTATE_SAMPLE ?= 80
MUTATE_SEED ?= 1
MUTATE_DB := out_mutate/session.sqlite

$(MUT)/cosmic-ray: pyproject.toml
	test -x $(MUT)/python || $(PY) -m venv .venv-mutate
	$(MUT)/python -m pip install --quiet $$($(MUT)/python -c "import tomllib; \
	  print(' '.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['optional-dependencies']['dev']))")
	touch $@

mutate: $(STAMP) $(MUT)/cosmic-ray
	mkdir -p out_mutate
	$(MUT)/cosmic-ray init scripts/cosmic-ray.toml $(MUTATE_DB) --force
	$(MUT)/cr-filter-operators $(MUTATE_DB) scripts/cosmic-ray.toml
	$(MUT)/python scripts/mutate_sample.py sample $(MUTATE_DB) $(MUTATE_SAMPLE) $(MUTATE_SEED)
	$(MUT)/cosmic-ray exec scripts/cosmic-ray.toml $(MUTATE_DB)
	$(MUT)/cr-report $(MUTATE_DB) --surviving-only --show-diff > out_mutate/survivors.txt
	$(MUT)/python scripts/mutate_sample.py score $(MUTATE_DB)
	git diff --quiet -- dolfinx_meshfree/materials/_hujeux_kernel.py

clean-venv:
	rm -rf .venv .venv-mutate
