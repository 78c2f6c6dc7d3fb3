# Quick start: `make demo` then `make test`. Both create .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint fuzz bench train clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

# The Khronos glTF validator the tests run (npm); skipped where there is no npm.
NODE_STAMP := node_modules/.installed
$(NODE_STAMP): package.json
	if command -v npm >/dev/null 2>&1; then npm install --no-audit --no-fund --loglevel=error && touch $(NODE_STAMP); fi

demo: $(STAMP)
	bash examples/complete_keys.sh

# The layer contract in pyproject.toml ([tool.importlinter]), then every test, slowest listed.
lint: $(STAMP)
	$(BIN)/lint-imports

test: $(STAMP) $(NODE_STAMP) lint
	$(BIN)/python -m pytest -q --durations=15

# The fuzz test with a longer budget than make test's 200 mutated files.
fuzz: $(STAMP)
	TWEENKIT_FUZZ_EXAMPLES=3000 $(BIN)/python -m pytest -q tests/test_fuzz.py

bench: $(STAMP)
	$(BIN)/python bench/bvh_io.py

train: $(STAMP)
	$(BIN)/tweenkit train --data ../shared/data/bandai-namco-motion-2.zip --split ../shared/data/bandai-namco-motion-2.split.json \
		-o runs/twtr --config configs/twtr_cpu.toml

clean:
	rm -rf $(VENV) build *.egg-info node_modules
