# One entry point for set-up, the demo and the tests on a fresh machine.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: setup demo test lint gallery clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip

setup: $(BIN)/python
	# torch first and pinned, so pip takes the on-disk CPU build.
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e '.[speech,test]'

demo: setup
	$(BIN)/python -m demo.run --text "pass me the pliers" --out out/demo

test: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint:
	$(BIN)/ruff check .

gallery:
	$(BIN)/python -m objects.gallery --out out/gallery

clean:
	rm -rf $(VENV) out
