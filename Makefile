# Two commands do all the set-up: `make demo` and `make test`.
# Both create .venv when missing, install the package with its dependencies when
# pyproject.toml changed, install the system library Open3D needs (and, for `make test`,
# Debian's Chromium for the browser tests), then do their job.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-$(shell sha1sum pyproject.toml | cut -c1-12)
OUT    ?= out/demo
ARENA_VENV  := .venv-arena
ARENA_PY    := $(ARENA_VENV)/bin/python
ARENA_STAMP := $(ARENA_VENV)/.installed-$(shell sha1sum benchmarks/planner_arena.requirements.txt | cut -c1-12)

.PHONY: setup demo test bench arena clean syslibs

setup: syslibs $(STAMP)

syslibs:
	@bash .ci/ensure-system-libs.sh

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check --upgrade "pip>=23"
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[dev,bench,csf,patchwork,smrf,geo,view,browser,sweep]'
	@rm -f $(VENV)/.installed-*
	@touch $@

demo: setup
	$(VENV)/bin/ompl-tactical demo --out $(OUT)

test: setup
	@bash .ci/ensure-chromium.sh
	$(PY) -m pytest -q

bench: setup
	$(PY) benchmarks/terrain_build.py
	$(PY) benchmarks/astar.py
	$(PY) benchmarks/trajectory.py
	$(PY) benchmarks/ompl_callbacks.py
	$(PY) benchmarks/segmentation.py
	$(PY) benchmarks/guidance.py

# Planner Arena on a fresh benchmark database, in headless Chromium (Debian's package):
# screenshots in out/arena, exit 1 on any Shiny or page error. Planner Arena and Playwright
# live in their own environment (see benchmarks/planner_arena.requirements.txt).
$(ARENA_STAMP): benchmarks/planner_arena.requirements.txt
	@test -x $(ARENA_PY) || $(PYTHON) -m venv $(ARENA_VENV)
	@$(ARENA_PY) -m pip install -q --disable-pip-version-check -r benchmarks/planner_arena.requirements.txt
	@rm -f $(ARENA_VENV)/.installed-*
	@touch $@

arena: setup $(ARENA_STAMP)
	@bash .ci/ensure-chromium.sh
	$(ARENA_PY) benchmarks/planner_arena.py --bench-python $(PY) --out out/arena

clean:
	rm -rf $(VENV) $(ARENA_VENV) out .pytest_cache .hypothesis
