# Two commands do all the set-up: `make demo` and `make test`.
# Both create .venv when missing, install the package with its dependencies when
# pyproject.toml changed, install the system library Open3D needs, then do their job.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-$(shell sha1sum pyproject.toml | cut -c1-12)
OUT    ?= out/demo

.PHONY: setup demo test bench clean syslibs

setup: syslibs $(STAMP)

syslibs:
	@bash .ci/ensure-system-libs.sh

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check --upgrade "pip>=23"
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[dev,bench,csf,patchwork,smrf]'
	@rm -f $(VENV)/.installed-*
	@touch $@

demo: setup
	$(VENV)/bin/ompl-tactical demo --out $(OUT)

test: setup
	$(PY) -m pytest -q

bench: setup
	$(PY) benchmarks/terrain_build.py
	$(PY) benchmarks/astar.py
	$(PY) benchmarks/trajectory.py
	$(PY) benchmarks/ompl_callbacks.py
	$(PY) benchmarks/segmentation.py
	$(PY) benchmarks/guidance.py

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis
