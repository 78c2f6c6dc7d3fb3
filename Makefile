# Quick start: `make demo` then `make test`. Both create .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The CPU build of torch: PyTorch's CPU index beside PyPI (its 2.13.0+cpu wins over PyPI's CUDA 2.13.0);
# a machine that cannot reach it takes whatever local wheel pip is configured with (one retry: an
# unreachable index cost about 8 s a package with pip's five).
TORCH_INDEX ?= https://download.pytorch.org/whl/cpu

.PHONY: demo test lint fuzz docs plots bench train train-varied train-stage10 train-stage11 train-stage12 train-stage13 train-stage14 train-stage15 train-stage16 train-stage17 train-stage18 train-stage19 clean web

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q --retries 1 torch==2.13.0 --extra-index-url $(TORCH_INDEX)
	$(BIN)/pip install -q -e '.[test,train,dask,fbx,docs]'
	touch $(STAMP)

# The front end (three.js, bundled by esbuild into tweenkit/web/dist, which the package ships)
# and the Khronos glTF validator the tests run, from npm, pinned by package-lock.json.
NODE_STAMP := node_modules/.installed
$(NODE_STAMP): package.json package-lock.json
	npm ci --no-audit --no-fund --loglevel=error
	touch $(NODE_STAMP)

WEB := tweenkit/web/dist/view.js
$(WEB): $(NODE_STAMP) $(wildcard tweenkit/web/src/*.js)
	npm run -s build
web: $(WEB)

# The browser tests drive Debian's Chromium headless (Playwright, from the test extras).
CHROMIUM := /usr/bin/chromium
$(CHROMIUM):
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	else echo "note: the browser tests need Debian's chromium (sudo apt-get install chromium); they skip without it"; fi

# The FBX and character tests check that Blender imports what tweenkit writes (Debian's blender, and
# python3-numpy for its glTF importer; they skip without it).
BLENDER := /usr/bin/blender
$(BLENDER):
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends blender python3-numpy; \
	else echo "note: the Blender import tests need Debian's blender (sudo apt-get install blender); they skip without it"; fi

# Blender 4.2 LTS as a Python module (bpy, from PyPI; about 500 MB) for the character tests' USD
# import check: Debian's Blender is built without USD. They skip without it.
BPY := .venv-bpy/bin/python
$(BPY):
	$(PY) -m venv .venv-bpy && .venv-bpy/bin/pip install -q --retries 1 'bpy==4.2.*' || echo "note: no bpy: the Blender USD import tests skip"

demo: $(STAMP) $(WEB)
	bash examples/complete_keys.sh

# The layer contract in pyproject.toml ([tool.importlinter]) and ruff's format and rules ([tool.ruff]);
# make test runs it before every test, slowest listed.
lint: $(STAMP)
	$(BIN)/lint-imports
	$(BIN)/ruff format --check tweenkit tests bench examples docs
	$(BIN)/ruff check tweenkit tests bench examples docs

test: $(STAMP) $(WEB) $(CHROMIUM) $(BLENDER) $(BPY) lint
	$(BIN)/python -m pytest -q --durations=15

# The fuzz tests with a longer budget than make test's 300 mutated files in process and 24 through
# the console script (slerp, twtr and auto drawn for each).
fuzz: $(STAMP)
	TWEENKIT_FUZZ_EXAMPLES=3000 TWEENKIT_FUZZ_PROCESSES=300 $(BIN)/python -m pytest -q tests/test_fuzz.py

# The documentation site from docs/ (MkDocs, Material theme) into site/, strict: a broken link, a
# missing page or a warning fails it (tests/test_docs.py runs the same build in make test).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# The results page's figures and tables, from the benchmark JSON in docs/results/.
plots: $(STAMP)
	$(BIN)/python bench/plots.py

bench: $(STAMP)
	$(BIN)/python bench/bvh_io.py

DATA = --data ../shared/data/bandai-namco-motion-2.zip --split ../shared/data/bandai-namco-motion-2.split.json
VARIED = ../shared/data/varied-motion.zip

# Stages 10 and on: train configs/twtr_$(1).toml into runs/twtr_$(1) from the weights in $(2) (a run
# again resumes it), then calibrate it as stage 6 was.
define calibrate_stage
	$(BIN)/tweenkit calibrate $(DATA) -c runs/twtr_$(1) --posture --varied $(VARIED)
endef
define train_stage
	$(BIN)/tweenkit train $(DATA) -o runs/twtr_$(1) --config configs/twtr_$(1).toml --init $(2)
	$(call calibrate_stage,$(1))
endef

# Stages 1-4 of the packaged model: stage 1 on SLERP-filled windows, stage 2 fine-tuned on cubic-filled
# ones, stage 3 fine-tuned with other postures and reversed windows, stage 4 fine-tuned longer at a
# lower learning rate, then calibrated on such postures (packaged until stage 6: make train-varied).
train: $(STAMP)
	$(BIN)/tweenkit train $(DATA) -o runs/twtr --config configs/twtr_cpu.toml
	$(BIN)/tweenkit train $(DATA) -o runs/twtr_cubic --config configs/twtr_cubic.toml --init runs/twtr
	$(BIN)/tweenkit train $(DATA) -o runs/twtr_posture --config configs/twtr_posture.toml --init runs/twtr_cubic
	$(BIN)/tweenkit train $(DATA) -o runs/twtr_stage4 --config configs/twtr_stage4.toml --init runs/twtr_posture
	$(BIN)/tweenkit calibrate $(DATA) -c runs/twtr_stage4 --posture

clean:
	rm -rf $(VENV) build *.egg-info node_modules tweenkit/web/dist

# Stage 6, packaged until stage 18 (issue #23; about 65 minutes on 2 CPU cores): stage 4 fine-tuned with the
# varied-motion pack mixed in (configs/twtr_varied.toml), 3,000 steps and then resumed to 6,000 (the
# cosine restarting, as the shipped run did), then calibrated on both datasets' validation windows.
train-varied: $(STAMP)
	$(BIN)/tweenkit train $(DATA) -o runs/twtr_varied --config configs/twtr_varied.toml --init runs/twtr_stage4 --steps 3000
	$(BIN)/tweenkit train $(DATA) -o runs/twtr_varied --config configs/twtr_varied.toml --steps 6000
	$(BIN)/tweenkit calibrate $(DATA) -c runs/twtr_varied --posture --varied $(VARIED)

# Stage 10 (issue #23; 65-110 minutes on 2 CPU cores, resumable: run it again to go on from the
# last checkpoint): stage 6 (make train-varied) fine-tuned with each varied category but the idles given about
# 880 steps' worth of its own windows (configs/twtr_stage10.toml), then calibrated as stage 6 was.
# Judged by docs/rules/stage10.txt and not shipped (docs/benchmarks.md, "Stage 10 judged").
train-stage10: train-varied
	$(call train_stage,stage10,runs/twtr_varied)

# Stage 11 (issue #23; about 85 minutes on 2 CPU cores, resumable): as stage 10, with the sources drawn
# per layout, the varied categories filling most of the sparse batches (configs/twtr_stage11.toml).
# Judged by docs/rules/stage11.txt and not shipped (docs/benchmarks.md, "Stage 11 judged").
train-stage11: train-varied
	$(call train_stage,stage11,runs/twtr_varied)

# Stage 12 (issue #23; about 80 minutes on 2 CPU cores, resumable): stage 11 trained on with DeepMimic
# cut to 0.05 of the sparse batches (configs/twtr_stage12.toml); stage 11 is finished (or resumed) first.
# Judged by docs/rules/stage12.txt and not shipped (docs/benchmarks.md, "Stage 12 judged").
train-stage12: train-stage11
	$(call train_stage,stage12,runs/twtr_stage11)

# Stage 13 (issue #23; about 75 minutes on 2 CPU cores, resumable): stage 6 trained with stage 12's
# sources from the start, DeepMimic 0.05 of the sparse batches (configs/twtr_stage13.toml).
# Judged by docs/rules/stage13.txt and not shipped (docs/benchmarks.md, "Stage 13 judged").
train-stage13: train-varied
	$(call train_stage,stage13,runs/twtr_varied)

# Stage 14 (issue #23; 75-90 minutes on 2 CPU cores after stage 13, resumable): stage 13 trained on
# with its own sources (configs/twtr_stage14.toml); stage 13 is finished (or resumed) first.
# Judged by docs/rules/stage14.txt and not shipped (docs/benchmarks.md, "Stage 14 judged").
train-stage14: train-stage13
	$(call train_stage,stage14,runs/twtr_stage13)

# Stage 15 (issue #23; about 45 minutes on 2 CPU cores after stage 14, resumable): stage 14 trained on
# at half its learning rate (configs/twtr_stage15.toml); stage 14 is finished (or resumed) first.
# Judged by docs/rules/stage15.txt and not shipped (docs/benchmarks.md, "Stage 15 judged").
train-stage15: train-stage14
	$(call train_stage,stage15,runs/twtr_stage14)

# Stage 16 (issue #23; no training, 2 minutes after stage 15): the mean of stages 13, 14 and 15's
# weights (tweenkit average), calibrated as the others. Judged by docs/rules/stage16.txt and not
# shipped (docs/benchmarks.md, "Stage 16 judged").
train-stage16: train-stage15
	$(BIN)/tweenkit average runs/twtr_stage13 runs/twtr_stage14 runs/twtr_stage15 -o runs/twtr_stage16 --force
	$(call calibrate_stage,stage16)

# Stage 17 (issue #23; about 55 minutes on 2 CPU cores after stage 15, resumable): stage 15 trained
# on at two thirds of its learning rate (configs/twtr_stage17.toml); stage 15 is finished first.
# Judged by docs/rules/stage17.txt and not shipped (docs/benchmarks.md, "Stage 17 judged").
train-stage17: train-stage15
	$(call train_stage,stage17,runs/twtr_stage15)

# Stage 18, the packaged model (issue #23; about 40 minutes on 2 CPU cores after stage 17, resumable):
# stage 17 trained on with no DeepMimic window drawn (configs/twtr_stage18.toml). Judged by
# docs/rules/stage18.txt and shipped (docs/benchmarks.md, "Stage 18 judged"). From nothing: make
# train, then this (train-varied, stages 13, 14, 15 and 17 on the way; many hours on 2 CPU cores).
train-stage18: train-stage17
	$(call train_stage,stage18,runs/twtr_stage17)

# Stage 19 (issue #45, build item 3; about 20 minutes on 2 CPU cores, resumable): the packaged model
# (stage 18) trained on with the studios-dev pack's training sources mixed in
# (configs/twtr_stage19.toml), calibrated as the others. Judged by docs/rules/stage19.txt.
train-stage19: $(STAMP)
	$(BIN)/tweenkit train $(DATA) -o runs/twtr_stage19 --config configs/twtr_stage19.toml --init tweenkit/data/twtr_default
	$(call calibrate_stage,stage19)
