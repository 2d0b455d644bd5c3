# suspsweep: two commands on a fresh machine: `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
CONFIG ?= configs/paper_fig4.yaml
# numba's cache: the package picks one folder whatever starts it (NUMBA_CACHE_DIR, else
# ~/.cache/suspsweep/numba; docs/sweep.md), so make and a direct `suspsweep` share the compiled kernels

REPORT ?= docs/reproduction.md
REPORT_CONFIG ?= configs/paper_fig4.yaml
CLOSED_LOOP_CONFIG ?= configs/table1_country_road.yaml
SECOND_PAPER_CONFIG ?= configs/whitlock_semiactive.yaml
# the report's calibration section: the tire scan, the paper's published settings, the calibrated car
CALIBRATION_SCAN ?= configs/paper_fig4_tire_scan.yaml
CALIBRATION_TARGETS ?= configs/targets/paper_fig4.yaml
CALIBRATED_CONFIG ?= configs/paper_fig4_calibrated.yaml

# Everything `make run` writes is named after CONFIG (results/<name>...), and every step is a file
# rule: a second `make run` redoes only what is older than its inputs (config, sources, install).
NAME   := $(basename $(notdir $(CONFIG)))
OUT    := results/$(NAME)
SRC    := $(shell find src/suspsweep -name "*.py")
# the model kinds of the config (`- kind: NAME` lines); carpets and maps exist for reference models
KINDS  := $(shell sed -n 's/^[[:space:]]*-[[:space:]]*kind:[[:space:]]*\([a-z0-9_]*\).*/\1/p' $(CONFIG) 2>/dev/null)
# a scenario study (a `scenarios:` block) has one front per scenario: no single carpet or map to draw
SCENARIOS := $(shell grep -c '^scenarios:' $(CONFIG) 2>/dev/null)
# the reference models with a carpet and maps, asked of the model registry (suspsweep.physics.models);
# make builds this file first (installing if need be) and rereads the Makefile with it
CARPET_KINDS_MK := results/.carpet_kinds.mk
ifeq ($(filter clean,$(MAKECMDGOALS)),)
-include $(CARPET_KINDS_MK)
endif
REF_KINDS := $(if $(filter 0,$(SCENARIOS)),$(filter $(CARPET_KINDS),$(KINDS)))
CLOSED_LOOP_OUT := results/table1
RUN_FILES := $(OUT).parquet $(OUT)_fronts.parquet $(OUT)_fronts.png $(OUT)_explore.html \
	$(foreach k,$(REF_KINDS),$(OUT)_carpet_$(k).png $(OUT)_maps_$(k).json $(OUT)_maps_$(k).csv $(OUT)_maps_$(k).png) \
	$(if $(REF_KINDS),$(OUT)_freqresp.png) \
	$(CLOSED_LOOP_OUT).md $(CLOSED_LOOP_OUT).csv $(CLOSED_LOOP_OUT)_fig6.png

.PHONY: run test test-fast torture lint docs bench bench-scale report clean FORCE

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,dask,explore]'
	touch $(STAMP)

RUN_START := $(shell date +%s)

run: $(RUN_FILES)
	@echo "make run: results of $(CONFIG) and $(CLOSED_LOOP_CONFIG):"
	@for f in $(RUN_FILES); do \
		if [ $$(stat -c %Y $$f) -ge $(RUN_START) ]; then echo "  written     $$f"; else echo "  up to date  $$f"; fi; \
	done

# --force below replaces only a file that make found older than its inputs, or whose stored
# fingerprint is not the config's (a run by hand with --set or --method): the check stamp is
# touched only then, so make rebuilds on content, not only on timestamps
CHECK := results/.$(NAME).check
$(OUT).parquet: $(CONFIG) $(SRC) $(STAMP) $(CHECK)
	@mkdir -p results
	$(BIN)/suspsweep run $(CONFIG) --out $@ --force

$(CHECK): FORCE | $(STAMP)
	@mkdir -p results
	@$(BIN)/suspsweep info $(OUT).parquet --matches $(CONFIG) >/dev/null 2>&1 || touch $@
	@[ -e $@ ] || touch -d @0 $@

FORCE:

$(CARPET_KINDS_MK): src/suspsweep/physics/models.py $(STAMP)
	@mkdir -p results
	@$(BIN)/python -c "from suspsweep.physics.models import CARPET_KINDS; print('CARPET_KINDS :=', *CARPET_KINDS)" > $@

$(OUT)_fronts.parquet $(OUT)_fronts.png &: $(OUT).parquet
	$(BIN)/suspsweep pareto $< --out $(OUT)_fronts.parquet --plot $(OUT)_fronts.png --force

# one self-contained page to explore the study in a browser (plotly.js inlined)
$(OUT)_explore.html: $(OUT).parquet $(OUT)_fronts.parquet
	$(BIN)/suspsweep explore $^ --out $@ --force

$(OUT)_carpet_%.png: $(OUT).parquet
	$(BIN)/suspsweep plot carpet $< --model $* --out $@ --force

$(OUT)_freqresp.png: $(OUT).parquet
	$(BIN)/suspsweep plot freqresp $(CONFIG) --results $< --out $@ --force

$(OUT)_maps_%.json $(OUT)_maps_%.csv $(OUT)_maps_%.png: $(OUT)_fronts.parquet
	$(BIN)/suspsweep adapt $< --model $* --results $(OUT).parquet --out $(OUT)_maps_$*.json \
		--table $(OUT)_maps_$*.csv --plot $(OUT)_maps_$*.png --force

$(CLOSED_LOOP_OUT).md $(CLOSED_LOOP_OUT).csv $(CLOSED_LOOP_OUT)_fig6.png &: $(CLOSED_LOOP_CONFIG) configs/paper_fig4.yaml configs/roads/country_road_iso_c.csv $(SRC) $(STAMP)
	$(BIN)/suspsweep compare $(CLOSED_LOOP_CONFIG) --out $(CLOSED_LOOP_OUT) --force

# two pytest workers (pytest-xdist): the suite is one process busy at a time, CI has two cores;
# loadgroup keeps the browser tests on one worker (one Chromium, one set of pages)
test: $(STAMP) lint
	$(BIN)/python -m pytest -q -m "not torture" -n 2 --dist loadgroup --durations=25

# the inner loop: what make test runs but the end-to-end tests marked slow
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow and not torture" -n 2 --dist loadgroup

lint: $(STAMP)
	$(BIN)/ruff check .

# every case of tests/test_torture.py: kills at random moments, random damage, concurrent writers
torture: $(STAMP)
	$(BIN)/python -m pytest -q tests/test_torture.py

# pymoo (NSGA-II baseline of the refinement benchmark) is a bench-only dependency
bench: $(STAMP)
	mkdir -p results
	$(BIN)/pip install --quiet -e '.[bench]'
	$(BIN)/python bench/bench_kernel.py --out results/bench_kernel.md
	$(BIN)/python bench/bench_sweep.py --out results/bench_sweep.md
	$(BIN)/python bench/bench_refine.py --out results/bench_refine.md
	$(BIN)/python bench/bench_explore.py --out results/bench_explore.md
	cat results/bench_kernel.md results/bench_sweep.md results/bench_refine.md results/bench_explore.md $(wildcard results/bench_scale.md) > results/bench.md

# whole `suspsweep run` processes from 10^3 to 10^6 points, 1 and 2 jobs, beside the machine's ceiling
bench-scale: $(STAMP)
	mkdir -p results
	$(BIN)/python bench/bench_scale.py --out results/bench_scale.md
	$(BIN)/python bench/bench_large.py --out results/bench_large.md
	cat $(wildcard results/bench_kernel.md results/bench_sweep.md results/bench_refine.md) results/bench_scale.md results/bench_large.md > results/bench.md
	@echo "wrote results/bench.md"

docs: $(STAMP)
	$(BIN)/python -c "from suspsweep.files.nomenclature import markdown; print(markdown(), end='')" > docs/nomenclature.md

report: $(STAMP)
	$(BIN)/suspsweep report $(REPORT_CONFIG) --out $(REPORT) --closed-loop $(CLOSED_LOOP_CONFIG) \
		--second-paper $(SECOND_PAPER_CONFIG) --calibration $(CALIBRATION_SCAN) --targets $(CALIBRATION_TARGETS) \
		--calibrated $(CALIBRATED_CONFIG) --force

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis build src/*.egg-info
