# ResMPC top-level targets. `make demo` and `make test` work on a fresh clone.
PY      ?= .venv/bin/python
CONFIG  ?= configs/acc.toml
OUT     ?= build/acc
JOBS    ?= 2
GEN     ?= generated_c
CBUILD  ?= build/c
OFFLINE_SRC := $(wildcard offline/*.py)

.PHONY: setup test demo offline codegen ctest clean worstcase plant2 paperclaim regime value

# the venv at the pinned versions of constraints.txt (bit-reproducible offline sets and generated_c/)
.venv/.stamp: pyproject.toml constraints.txt
	python3 -m venv .venv
	.venv/bin/pip install --upgrade pip setuptools wheel
	.venv/bin/pip install -c constraints.txt -e '.[test]'
	touch $@

# system packages (cross toolchain, QEMU, clang sanitizers, valgrind) when missing, then the venv
setup: .venv/.stamp daqp
	bash tools/setup_system.sh

# DAQP's C sources for the fixed-feedback horizons (cmake/daqp_ff.cmake): its PyPI source distribution,
# pinned and hash-checked, unpacked into build/daqp_sdist/ (third-party code is never committed)
DAQP_VERSION ?= 0.11.0
DAQP_SHA256  ?= 2f27baf18d2acca14186498e651b34e0bed455627e777d3fd8ba655e7e40f920
DAQP_DIR     := build/daqp_sdist/daqp-$(DAQP_VERSION)
.PHONY: daqp
daqp: $(DAQP_DIR)/csrc/src/daqp.c
$(DAQP_DIR)/csrc/src/daqp.c: | .venv/.stamp
	rm -rf $(DAQP_DIR)
	$(PY) -m pip download daqp==$(DAQP_VERSION) --no-binary daqp --no-deps -d build/daqp_sdist
	echo "$(DAQP_SHA256)  build/daqp_sdist/daqp-$(DAQP_VERSION).tar.gz" | sha256sum -c -
	tar -xzf build/daqp_sdist/daqp-$(DAQP_VERSION).tar.gz -C build/daqp_sdist
	touch $@

offline: setup
	$(PY) -m resmpc.runtime.cli offline --config $(CONFIG) --out $(OUT) --jobs $(JOBS)

# offline sets only when stale (config or offline sources newer), then the generated C
# (unchanged files keep their mtime) and the libraries/tests in $(CBUILD)
$(OUT)/sets.json: $(CONFIG) $(OFFLINE_SRC) | .venv/.stamp
	$(PY) -m resmpc.runtime.cli offline --config $(CONFIG) --out $(OUT) --jobs $(JOBS)

# `make codegen` = one `resmpc codegen` call (data only: configuration headers + tables; the C code is
# codegen/c/, compiled directly) + the CMake build by the build module (`resmpc compile`: resmpc.codegen.build, the
# one place CMake is invoked; with the C unit tests for `make ctest`). WITH_DF=1 (default): also the
# disturbance-feedback horizons (--feedback full, the paper's method); WITH_DF=0: not (faster). WITH_FF=1
# (default): the fixed-feedback horizons on DAQP (--feedback fixed, NOT IN THE PAPER). Every kind generated
# is compiled (DAQP's sources from `make daqp`, a prerequisite), or the build fails naming what is missing.
# PREFIX: the C symbol prefix (libPREFIX).
WITH_DF ?= 1
WITH_FF ?= 1
PREFIX  ?= resmpc
comma   := ,
FEEDBACK = $(subst $() $(),$(comma),$(strip $(if $(filter 1,$(WITH_DF)),full) $(if $(filter 1,$(WITH_FF)),fixed)))
codegen: $(OUT)/sets.json | .venv/.stamp daqp
	$(PY) -m resmpc.runtime.cli codegen --sets $(OUT)/sets.json --out $(GEN) --feedback '$(FEEDBACK)' --prefix $(PREFIX)
	$(PY) -m resmpc.runtime.cli compile --gen $(GEN) --out $(CBUILD) --feedback '$(FEEDBACK)' --tests --jobs $(JOBS)

ctest: codegen
	cd $(CBUILD) && ctest --output-on-failure

# the whole suite on $(JOBS) pytest-xdist workers (one test file per worker at a time, so a module's fixtures
# are built once); the ACC sets first, by the rule above, so the workers share them (tests/conftest.py)
test: setup $(OUT)/sets.json
	$(PY) -m pytest -q -n $(JOBS) --dist loadfile

# demo: offline sets (when stale) + generated C library, then every study of issue 14 at demo sizes for ACC and
# the second plant (sizes below; the full studies are `make worstcase`, `make paperclaim`, `make regime`).
# Every part is timed by tools/timed.sh into out/DEMO.md (part, sizes, wall seconds).
# Measured on the loaded 2-core machine (several agents): see out/DEMO.md of a run.
DEMO_LOG      ?= /dev/null
DEMO_WC_RUNS  ?= 20
DEMO_PC_RUNS  ?= 3
DEMO_RG_FLAGS ?= --runs 3
DEMO_SIZES = WC_RUNS=$(DEMO_WC_RUNS) PC_RUNS=$(DEMO_PC_RUNS) RG_FLAGS="$(DEMO_RG_FLAGS)" VALUE_SIZE=demo \
  DEMO_LOG=out/DEMO.md
demo: setup codegen
	@mkdir -p out && printf '# make demo: parts, sizes and wall time on this machine\n\n| part (sizes) | wall [s] |\n|---|---|\n' > out/DEMO.md
	@tools/timed.sh out/DEMO.md "$(basename $(notdir $(CONFIG))) experiment (10 runs per scenario, config t_final)" \
	  $(PY) -m resmpc.runtime.cli experiment --config $(CONFIG) --sets $(OUT)/sets.json --out out/$(basename $(notdir $(CONFIG)))
	$(MAKE) --no-print-directory worstcase $(DEMO_SIZES) WC_FLAGS="--t-final 6 --adversaries greedy"
	$(MAKE) --no-print-directory paperclaim $(DEMO_SIZES)
	$(MAKE) --no-print-directory regime $(DEMO_SIZES)
	$(MAKE) --no-print-directory value $(DEMO_SIZES)
	$(MAKE) --no-print-directory plant2 $(DEMO_SIZES)
	@cat out/DEMO.md
	@echo "demo outputs: out/<plant>/ (REPORT.md, table.md, summary.json, *.png, worstcase/, paper_claim/, regime/), out/DEMO.md; offline report: $(OUT)/report.txt"

# Worst case inside the certified budget (runtime/studies/worstcase.py): every controller against the adversary of
# runtime/sim/adversary.py on the same seeds -> out/<config>/worstcase/ (WORSTCASE.md, table.md, summary.json, *.png)
# (the full study: 100 runs, all three adversaries; 1164 s for ACC on the loaded machine. The demo: 20 runs, greedy)
WC_RUNS  ?= 100
WC_FLAGS ?= --t-final 6
worstcase: setup
	@tools/timed.sh $(DEMO_LOG) "$(basename $(notdir $(CONFIG))) worstcase ($(WC_RUNS) runs, $(WC_FLAGS))" $(PY) -m resmpc.runtime.cli worstcase --config $(CONFIG) --sets $(OUT)/sets.json --lib $(CBUILD)/libresmpc.so \
	  --runs $(WC_RUNS) --out out/$(basename $(notdir $(CONFIG)))/worstcase $(WC_FLAGS)

# The paper's 38 % (runtime/studies/paper_claim.py): labelled baseline variants x protocols -> out/<config>/paper_claim/
# (the full table: 10 runs per cell, 476 s for ACC on the loaded machine; the demo: 3 runs)
PC_RUNS ?= 10
PC_FLAGS ?=
paperclaim: setup
	@tools/timed.sh $(DEMO_LOG) "$(basename $(notdir $(CONFIG))) paperclaim ($(PC_RUNS) runs per cell $(PC_FLAGS))" $(PY) -m resmpc.runtime.cli paperclaim --config $(CONFIG) --sets $(OUT)/sets.json --lib $(CBUILD)/libresmpc.so \
	  --runs $(PC_RUNS) --out out/$(basename $(notdir $(CONFIG)))/paper_claim $(PC_FLAGS)

# Regime map (runtime/studies/regime.py): improvement and violation rate vs attack start x x0 scale x omega
# -> out/<config>/regime/ (regime.png, regime.json, REGIME.md). Default 3 x 3 x 2 cells, 3 runs of 4 s each.
RG_FLAGS ?=
regime: setup
	@tools/timed.sh $(DEMO_LOG) "$(basename $(notdir $(CONFIG))) regime (3 x 3 x 2 cells, 4 s $(RG_FLAGS))" \
	  $(PY) -m resmpc.runtime.cli regime --config $(CONFIG) --sets $(OUT)/sets.json --lib $(CBUILD)/libresmpc.so \
	  --out out/$(basename $(notdir $(CONFIG)))/regime --quiet $(RG_FLAGS) \
	  --command-text "make regime CONFIG=$(CONFIG) RG_FLAGS='$(RG_FLAGS)'"

# Value table (runtime/studies/value.py): resilient with disturbance feedback / with fixed feedback / robust fixed q /
# sat(K_q x) / nominal MPC under the nominal and stress scenarios and the worst-case adversaries, with Clopper-Pearson
# bounds, cost terms and each controller's region of attraction under the adversary -> out/<config>/value/
# (VALUE.md, summary.json, value_roa.png), also rendered into out/<config>/REPORT.md when the experiment's summary is
# there. Sizes per plant (VALUE_SIZE=full, the default of `make value`: 100 runs per cell; VALUE_SIZE=demo in
# `make demo`: 10 runs per cell, a coarser lattice); VALUE_FLAGS overrides them.
VALUE_SIZE ?= full
VALUE_full_acc ?= --runs 100 --t-final 6 --roa-grid 9
VALUE_full_unstable_pendulum ?= --runs 100 --roa-grid 21
VALUE_demo_acc ?= --runs 10 --t-final 6 --roa-grid 4
VALUE_demo_unstable_pendulum ?= --runs 10 --roa-grid 9
VALUE_FLAGS ?= $(VALUE_$(VALUE_SIZE)_$(basename $(notdir $(CONFIG))))
value: setup
	@tools/timed.sh $(DEMO_LOG) "$(basename $(notdir $(CONFIG))) value table ($(VALUE_FLAGS))" \
	  $(PY) -m resmpc.runtime.cli value --config $(CONFIG) --sets $(OUT)/sets.json --lib $(CBUILD)/libresmpc.so \
	  --out out/$(basename $(notdir $(CONFIG)))/value --quiet $(VALUE_FLAGS) \
	  $(if $(wildcard out/$(basename $(notdir $(CONFIG)))/summary.json),--attach out/$(basename $(notdir $(CONFIG)))) \
	  --command-text "make value CONFIG=$(CONFIG) VALUE_FLAGS='$(VALUE_FLAGS)'"

# The second plant (open-loop unstable pendulum, configs/unstable_pendulum.toml) through the whole pipeline:
# offline sets, generated C (N_t = 1 + disturbance-feedback horizons, the paper's method, and the fixed-feedback
# horizons as the option: PLANT2_DF=0 builds N_t = 1 + fixed feedback only), experiment, worst case, paper claim,
# regime map, value table -> out/unstable_pendulum/. The codegen + build is timed into DEMO_LOG (out/DEMO.md).
PLANT2 ?= configs/unstable_pendulum.toml
PLANT2_DF ?= 1
P2 := $(basename $(notdir $(PLANT2)))
plant2: setup
	@tools/timed.sh $(DEMO_LOG) "$(P2) offline sets (when stale) + codegen + build (WITH_DF=$(PLANT2_DF), WITH_FF=1)" \
	  $(MAKE) --no-print-directory codegen CONFIG=$(PLANT2) OUT=build/$(P2) GEN=build/gen_$(P2) CBUILD=build/c_$(P2) \
	  WITH_DF=$(PLANT2_DF)
	@tools/timed.sh $(DEMO_LOG) "$(P2) experiment (10 runs per scenario, config t_final)" \
	  $(PY) -m resmpc.runtime.cli experiment --config $(PLANT2) --sets build/$(P2)/sets.json --lib build/c_$(P2)/libresmpc.so \
	  --out out/$(P2)
	$(MAKE) --no-print-directory worstcase CONFIG=$(PLANT2) OUT=build/$(P2) CBUILD=build/c_$(P2) WC_FLAGS="--t-final 3 --adversaries greedy,large_u"
	$(MAKE) --no-print-directory paperclaim CONFIG=$(PLANT2) OUT=build/$(P2) CBUILD=build/c_$(P2)
	$(MAKE) --no-print-directory regime CONFIG=$(PLANT2) OUT=build/$(P2) CBUILD=build/c_$(P2)
	$(if $(filter 1,$(PLANT2_DF)),$(MAKE) --no-print-directory value CONFIG=$(PLANT2) OUT=build/$(P2) CBUILD=build/c_$(P2),\
	  @echo "plant2: no value table with PLANT2_DF=0 (it compares the disturbance-feedback controller)")

clean:
	rm -rf build out

# Benchmark of the online step (not a test; ~6 min on 2 shared cores): generated C (pure-C loop + ctypes) vs the
# Python reference, CasADi + Ipopt and OSQP from Python on the same closed-loop states, N_t = 1 / FF step /
# DF step, + callgrind counts, + its own row for DF states at relative offsets 1e-7, 1e-6, 1e-4 from every DF pair's
# boundary (bench/df_near.py: statuses, verdict and step times; +5 min the first time, its states are cached in
# build/bench/df_near/) -> build/bench/bench.json, bench.md. Needs the library of `make codegen`.
BENCH_FLAGS ?=
.PHONY: bench
bench: setup
	$(PY) bench/bench.py --sets $(OUT)/sets.json --lib-dir $(CBUILD) --out build/bench $(BENCH_FLAGS)

# DF solver work per cold step for several proximal weights and horizon orders (deterministic work counts, so a
# busy machine does not change it; docs/DF_SOLVER.md): build/prox_sweep/df_prox_sweep.json. Needs the states
# `make bench` saves in build/bench/ (~5 min: one library build per weight).
.PHONY: bench-prox
bench-prox: setup
	$(PY) bench/df_prox_sweep.py --states build/bench/x0.bin build/bench/x0_boundary.bin --build build/prox_sweep \
	  --out build/prox_sweep/df_prox_sweep.json

# Long C-vs-reference campaign for the DF solvers (every generated (q, N_t), 200 seeded x0 each):
# build/agreement/agreement.json. Not part of `make test` (~10-20 min).
.PHONY: agreement
agreement: setup
	$(PY) bench/agreement.py --sets $(OUT)/sets.json --out build/agreement --samples 200

# libFuzzer + ASan + UBSan campaign on the generated C (tests/fuzz/fuzz.py): one fuzzer process,
# FUZZ_SECONDS per target -> build/fuzz/fuzz.json (crash inputs under build/fuzz/<target>/crashes/).
# FUZZ_TARGETS: ecu (resmpc_solve/_step(_with), ECU profile ff: clip + DAQP), control (resmpc_control
# with corrupted state, ff), n1 (clip only), df (host build DF + FF, with resmpc_df_solve: the constraint-generation solver on DAQP),
# control_df (resmpc_control with corrupted state in the host build: the DF horizons and their warm cut pools)
FUZZ_SECONDS ?= 600
FUZZ_TARGETS ?= ecu
.PHONY: fuzz
fuzz: setup
	$(PY) tests/fuzz/fuzz.py --targets $(FUZZ_TARGETS) --seconds $(FUZZ_SECONDS) --out build/fuzz

# valgrind memcheck (no errors, no leaks) on the C unit tests of the ECU profile + the mock-DF test
.PHONY: valgrind
valgrind: setup
	$(PY) -m pytest -q tests/fuzz/test_valgrind.py

# ECU build and emulated run (ecu/ecu_tool.py, ~4 min): cross-compile the ECU profiles (ECU_PROFILE df = clip +
# DF horizons, the paper's method, the default; ff = clip + fixed-feedback horizons on DAQP; n1 = N_t = 1 only;
# ff and n1 run as companions unless ECU_FLAGS=--only) + the firmware in ecu/ for a Cortex-M4F, replay recorded
# closed-loop calls under qemu-system-arm (mps2-an386), compare with the same profile built for the host
# (ECU_HOST/<profile>) -> $(ECU_OUT)/replay_report.json, $(ECU_OUT)/size.json
ECU_OUT     ?= build/ecu
ECU_HOST    ?= build/ecu_host
ECU_PROFILE ?= df
ECU_FLAGS   ?=
.PHONY: ecu
ecu: setup $(OUT)/sets.json
	$(PY) ecu/ecu_tool.py all --profile $(ECU_PROFILE) --config $(CONFIG) --sets $(OUT)/sets.json --gen $(GEN) \
	  --out $(ECU_OUT) --host-build $(ECU_HOST) --daqp-dir $(DAQP_DIR) --jobs $(JOBS) $(ECU_FLAGS)

# The exact step on the ECU (no work budget: RESMPC_ECU_BUDGET=0,0), every profile incl. df_f32 -> build/ecu_exact/
.PHONY: ecu-exact
ecu-exact: setup $(OUT)/sets.json
	RESMPC_ECU_BUDGET=0,0 $(PY) ecu/ecu_tool.py all --profile $(ECU_PROFILE) --config $(CONFIG) --sets $(OUT)/sets.json \
	  --gen $(GEN) --out build/ecu_exact --host-build build/ecu_host_exact --daqp-dir $(DAQP_DIR) --jobs $(JOBS) $(ECU_FLAGS)

# single vs double precision on the same states (bench/precision.py, docs/PRECISION.md) -> build/precision/precision.json
.PHONY: precision
precision: setup
	$(PY) bench/precision.py --sets $(OUT)/sets.json --gen $(GEN) --out build/precision --lp $(PRECISION_FLAGS)

# Where the Cortex-M4F spends its instructions (ecu/m4_profile.py, after `make ecu`, ~20 s): PC samples of the
# replay under QEMU, toolchain routines (software double) charged to their callers -> $(ECU_OUT)/<profile>/m4_profile.json
.PHONY: ecu-profile
ecu-profile: setup
	$(PY) ecu/m4_profile.py --profile $(ECU_PROFILE) --out $(ECU_OUT) --gen $(GEN) --daqp-dir $(DAQP_DIR)

# Monte-Carlo campaign on Dask (runtime/studies/campaign.py, docs/CAMPAIGNS.md): CAMPAIGN_RUNS seeded 20 s runs per cell
# (nominal, stress) x (oracle, detector) on the ECU-profile library -- build it first with `make codegen WITH_DF=0`.
# -> $(CAMPAIGN_OUT)/records.parquet, summary.json, summary.txt. RESUME=1 finishes an interrupted campaign.
CAMPAIGN_RUNS  ?= 10000
CAMPAIGN_OUT   ?= build/campaign
CAMPAIGN_FLAGS ?= --scenarios nominal,stress --modes oracle,detector --seed 0
RESUME         ?= 0
.PHONY: campaign campaign-bench grid-fine
campaign: setup
	@if [ "$(RESUME)" != 1 ]; then rm -rf $(CAMPAIGN_OUT); fi
	$(PY) -m resmpc.runtime.cli campaign --config $(CONFIG) --sets $(OUT)/sets.json --lib $(CBUILD)/libresmpc.so \
	  --runs $(CAMPAIGN_RUNS) --out $(CAMPAIGN_OUT) $(CAMPAIGN_FLAGS) $(if $(filter 1,$(RESUME)),--resume)

# campaign throughput (not a test): runs/s per core, per-run loop vs batched engine, 1 vs 2 workers
campaign-bench: setup
	$(PY) bench/campaign_bench.py --config $(CONFIG) --sets $(OUT)/sets.json --lib $(CBUILD)/libresmpc.so \
	  --out build/campaign_bench

# finer ACC grid (n_omega = 40, n_y = 6) on Dask with 1 and 2 workers: wall time, certified count, identical sets.json
grid-fine: setup
	$(PY) bench/fine_grid.py --config $(CONFIG) --n-omega 40 --n-y 6 --out build/fine_grid

# docs/RESULTS.md generated from the artefacts of make demo / ecu / fuzz / bench (tools/results.py): the ones
# that exist are copied into docs/results/, the page names each one's sha256 (tests/project/test_results_doc.py checks it)
.PHONY: results
results: | .venv/.stamp
	$(PY) tools/results.py --collect

# FMI 2.0 co-simulation FMU of the controller (resmpc.codegen.fmu, `resmpc fmu`; docs/GUIDE.md "FMU"): the generated
# data of $(GEN) (checked against the sets) compiled with the FMI wrapper -> $(FMU_OUT)/$(PREFIX)_<config>.fmu
# (binaries for this machine; the FMI headers come from the fmpy package of the test extra)
FMU_OUT ?= build/fmu
FMU_NAME = $(PREFIX)_$(basename $(notdir $(CONFIG)))
.PHONY: fmu
fmu: $(OUT)/sets.json | .venv/.stamp daqp
	$(PY) -m resmpc.runtime.cli fmu --sets $(OUT)/sets.json --gen $(GEN) --out $(FMU_OUT)/$(FMU_NAME).fmu --name $(FMU_NAME) --jobs $(JOBS)

# MISRA C:2012 check of the fixed C (tools/misra.py, docs/MISRA.md): cppcheck's misra addon on codegen/c/*.c with a
# generated, rule-text-free rule file -> build/misra/misra.json (findings per rule and category, what docs/MISRA.md
# does not cover). MISRA_BEFORE=old/misra.json adds an earlier run's counts (the "before" column of docs/RESULTS.md).
MISRA_BEFORE ?=
.PHONY: misra
misra: | .venv/.stamp
	$(PY) tools/misra.py --out build/misra $(if $(MISRA_BEFORE),--before $(MISRA_BEFORE))

# static analysis and line coverage of the fixed C (codegen/c): cppcheck with the checks of
# tests/c/test_static_analysis.py (also run by `make test`); gcov -> build/coverage/coverage.{json,md}
.PHONY: lint coverage
lint: | .venv/.stamp
	$(PY) -m pytest -q tests/c/test_static_analysis.py
coverage: $(OUT)/sets.json | .venv/.stamp
	$(PY) tools/coverage.py --sets $(OUT)/sets.json --gen $(GEN)
