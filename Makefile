# rowlib: the map of the work. `make help` lists the targets.
# Every path is relative to this folder (the repo root).

PYTHON_SYS ?= python3.11
VENV       := .venv
PY         := $(VENV)/bin/python
STAMP      := $(VENV)/.installed
PAPERMILL  := $(PY) -m papermill --kernel python3 --cwd $(CURDIR) --log-output --no-progress-bar
# run a command and append its row to results/runs.csv (target, commit, dirty, started_utc, wall_s, max_rss_mb, exit_status)
RUNLOG     := $(PY) -m rowlib.study.report run
# "n" under make -n, where a $(MAKE) line still runs: no row is logged for a dry run
DRYRUN      = $(findstring n,$(firstword -$(MAKEFLAGS)))

NOTEBOOKS  := $(sort $(wildcard notebooks/*.ipynb))
EXECUTED   := $(patsubst notebooks/%.ipynb,results/notebooks/%.ipynb,$(NOTEBOOKS))

.DEFAULT_GOAL := help
.PHONY: help env plants samples scenes tune figures test check whatif identify bench clean

help:  ## list the targets
	@grep -E '^[a-z][a-zA-Z_-]*:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/' | expand -t 12

env: $(STAMP)  ## create .venv/ with environment.txt and rowlib (editable)

$(STAMP): environment.txt pyproject.toml
	@command -v $(PYTHON_SYS) >/dev/null || { echo "need $(PYTHON_SYS) (set PYTHON_SYS=...)"; exit 1; }
	$(PYTHON_SYS) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r environment.txt
	$(PY) -m pip install --quiet --no-deps -e .
	touch $@

plants: $(STAMP)  ## regenerate the procedural plant and weed sprites in data/plants/
	$(PY) -m rowlib.twin.sprites data/plants

samples: $(STAMP)  ## regenerate the sample frames of data/samples/ (the README's quick start)
	$(PY) -m rowlib.twin.samples data/samples

scenes: $(STAMP)  ## render 500 CRBD-like twin scenes with ground truth into results/scenes/ (seeded; about 1.3 min of processor time)
	$(PY) -m rowlib.study.scenes results/scenes --n 500 --seed 0 --overwrite

tune: $(STAMP)  ## tune the self-calibrating method on the twin scenes, cross-validate on CRBD's tuning split: results/tables/tuning_*.csv; the calibrated methods' thresholds: calibrated_thresholds.csv
	$(PY) -m rowlib.study.tuning results/scenes
	$(PY) -m rowlib.study.crbd thresholds results/scenes

figures: $(STAMP)  ## execute every notebook, then write results/README.md; one row per run in results/runs.csv
	@$(if $(DRYRUN),,$(RUNLOG) figures -- )$(MAKE) --no-print-directory results/README.md

# the map of the results and where the reproduction stands, after every notebook has run (no run facts in it)
results/README.md: $(EXECUTED) rowlib/study/report.py $(wildcard results/*/*.csv)
	$(PY) -m rowlib.study.report readme

# per-notebook papermill parameters (the threshold explorer needs a live front end)
PARAMS_01_segmentation := -p interactive False

results/notebooks/%.ipynb: notebooks/%.ipynb $(STAMP) $(wildcard rowlib/*.py rowlib/*/*.py rowlib/*/*/*.py)
	@mkdir -p results/notebooks
	$(RUNLOG) $@ -- $(PAPERMILL) $(PARAMS_$*) $< $@.tmp.ipynb && mv $@.tmp.ipynb $@

test: $(STAMP)  ## run the unit tests
	$(PY) -m pytest -q

bench: $(STAMP)  ## time the fast path against the reference in one run (CI smoke: make bench BENCH_ARGS=--smoke)
	$(PY) bench/bench.py $(BENCH_ARGS)

check: $(STAMP)  ## reduced reproduction of Tables 1-8 on the paper's twin and, beside it, the field twin, each strict against data/paper/deviations_PRESET.csv (results/tables/twin_presets.csv)
	$(PY) -m rowlib.study.check --preset paper --beside field

whatif: $(STAMP)  ## notebook 09 at the check's size (~70 min): the choices the paper leaves open, results/tables/beyond_*.csv
	@mkdir -p results/notebooks
	$(RUNLOG) whatif -- $(PAPERMILL) -p per_offset 12 -p step_m 0.02 -p n_frames 40 -p cases_per_set 0 -p tables_dir results/tables \
		notebooks/09_open_choices.ipynb results/notebooks/09_open_choices_whatif.ipynb.tmp.ipynb \
		&& mv results/notebooks/09_open_choices_whatif.ipynb.tmp.ipynb results/notebooks/09_open_choices_whatif.ipynb

IDENTIFY_TRIALS ?= 300
identify: $(STAMP)  ## the paper preset identified on the calibration cells (not in CI; resumable, about 1-3 h): results/tables/paper_twin_search.csv, data/paper/twin_preset.csv; then one setting at a time about it, results/tables/paper_twin_cell_needs.csv
	$(RUNLOG) identify-search -- $(PY) -m rowlib.study.identify search --trials $(IDENTIFY_TRIALS)
	$(RUNLOG) identify-confirm -- $(PY) -m rowlib.study.identify confirm --top 5
	$(RUNLOG) identify-diagnose -- $(PY) -m rowlib.study.identify diagnose

clean:  ## remove results/cache, results/check and __pycache__ (keeps .venv and committed results)
	rm -rf results/cache results/check .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
