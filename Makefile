# ResMPC top-level targets. `make demo` and `make test` work on a fresh clone.
PY      ?= .venv/bin/python
CONFIG  ?= configs/acc.toml
OUT     ?= build/acc
JOBS    ?= 2

.PHONY: setup test demo offline clean

.venv/.stamp: pyproject.toml
	python3 -m venv .venv
	.venv/bin/pip install --upgrade pip setuptools wheel
	.venv/bin/pip install -e '.[test]'
	touch $@

setup: .venv/.stamp

offline: setup
	$(PY) -m resmpc.runtime.cli offline --config $(CONFIG) --out $(OUT) --jobs $(JOBS)

test: setup
	$(PY) -m pytest -q

demo: setup offline

clean:
	rm -rf build out
