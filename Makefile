# ResMPC top-level targets. `make demo` and `make test` work on a fresh clone.
PY      ?= .venv/bin/python
CONFIG  ?= configs/acc.toml
OUT     ?= build/acc
JOBS    ?= 2
GEN     ?= generated_c
CBUILD  ?= build/c
OFFLINE_SRC := $(wildcard offline/*.py)

.PHONY: setup test demo offline codegen ctest clean

.venv/.stamp: pyproject.toml
	python3 -m venv .venv
	.venv/bin/pip install --upgrade pip setuptools wheel
	.venv/bin/pip install -e '.[test]'
	touch $@

# system packages (cross toolchain, QEMU, clang sanitizers, valgrind) when missing, then the venv
setup: .venv/.stamp
	bash tools/setup_system.sh

offline: setup
	$(PY) -m resmpc.runtime.cli offline --config $(CONFIG) --out $(OUT) --jobs $(JOBS)

# offline sets only when stale (config or offline sources newer), then the generated C
# (unchanged files keep their mtime) and the libraries/tests in $(CBUILD)
$(OUT)/sets.json: $(CONFIG) $(OFFLINE_SRC) | .venv/.stamp
	$(PY) -m resmpc.runtime.cli offline --config $(CONFIG) --out $(OUT) --jobs $(JOBS)

# WITH_DF=1 (default): also emit the disturbance-feedback solvers' C (codegen/df_osqp.py) when present;
# the CMake option RESMPC_WITH_DF=AUTO then compiles them in (WITH_DF=0: N_t = 1 only, faster).
WITH_DF ?= 1
codegen: $(OUT)/sets.json | .venv/.stamp
	$(PY) -m resmpc.runtime.cli codegen --sets $(OUT)/sets.json --out $(GEN)
	@if [ "$(WITH_DF)" = 1 ] && [ -f codegen/df_osqp.py ]; then \
	  echo "$(PY) -m resmpc.codegen.df_osqp emit --sets $(OUT)/sets.json --out $(GEN)"; \
	  $(PY) -m resmpc.codegen.df_osqp emit --sets $(OUT)/sets.json --out $(GEN) || exit 1; fi
	cmake -S . -B $(CBUILD) -DCMAKE_BUILD_TYPE=Release -DRESMPC_GENERATED_DIR=$(abspath $(GEN)) \
	  -DRESMPC_WITH_DF=$(if $(filter 1,$(WITH_DF)),AUTO,OFF)
	cmake --build $(CBUILD) -j $(JOBS)

ctest: codegen
	cd $(CBUILD) && ctest --output-on-failure

test: setup
	$(PY) -m pytest -q

# demo: offline sets (when stale) + generated C library, then the paper's §5 experiments
# (detector in the loop, C controller, MPC baseline; ~2 min on 2 cores) into out/acc
demo: setup codegen
	$(PY) -m resmpc.runtime.cli experiment --config $(CONFIG) --sets $(OUT)/sets.json --out out/$(basename $(notdir $(CONFIG)))
	@echo "demo outputs: out/$(basename $(notdir $(CONFIG)))/ (REPORT.md, table.md, summary.json, *.png); offline report: $(OUT)/report.txt"

clean:
	rm -rf build out

# DF solver benchmark (not a test): build/bench/bench.json
.PHONY: bench
bench: setup
	$(PY) bench/bench.py --sets $(OUT)/sets.json --out build/bench

# Long C-vs-reference campaign for the DF solvers (every generated (q, N_t), 200 seeded x0 each):
# build/agreement/agreement.json. Not part of `make test` (~10-20 min).
.PHONY: agreement
agreement: setup
	$(PY) bench/agreement.py --sets $(OUT)/sets.json --out build/agreement --samples 200
