# ecu/Makefile -- cross build of the ResMPC ECU profiles for a Cortex-M4F (Debian gcc-arm-none-eabi + newlib).
# Driven by ecu/ecu_tool.py (top-level `make ecu`); usable alone:
#
#   make -C ecu BUILD=$PWD/build/ecu/ff REPLAY=$PWD/build/ecu/ff/replay_data.c               # profile ff (default)
#   make -C ecu PROFILE=n1 BUILD=$PWD/build/ecu/n1 REPLAY=$PWD/build/ecu/n1/replay_data.c    # profile n1
#   make -C ecu BUILD=$PWD/build/ecu df                                                     # DF objects (size only)
#
# PROFILE (one BUILD directory per profile; a changed PROFILE rebuilds the library objects):
#   ff  (default) N_t = 1 by the exact interval clip + the fixed-feedback horizons N_t = 2..N on DAQP:
#       the fixed C of FIXED (codegen/c: resmpc_clip.c, resmpc_step.c, resmpc_control.c, resmpc_detector.c,
#       resmpc_layout.c, resmpc_ff.c) and the generated data of GEN (resmpc_data.c, resmpc_ff_data.c)
#       with RESMPC_WITH_DF=0 RESMPC_WITH_FF=1 (our strict flags), plus DAQP's daqp.c, auxiliary.c,
#       factorization.c from its sdist (DAQP=..., `make daqp`; third-party: -w, not our flags)
#   df  the paper's method: N_t = 1 by the clip + the disturbance-feedback horizons N_t = 2..N
#       (codegen/c/resmpc_df.c on DAQP, resmpc_df_data.c; RESMPC_WITH_DF=1 RESMPC_WITH_FF=0)
#   n1  N_t = 1 only: the same without resmpc_ff.c and DAQP (RESMPC_WITH_DF=0 RESMPC_WITH_FF=0)
#   df_f32  profile df in single precision on the FPU: RESMPC_SINGLE_PRECISION (resmpc_real = float) for ours,
#       DAQP_SINGLE_PRECISION for DAQP; ours also with -fsingle-precision-constant -Wdouble-promotion
#       -Wfloat-conversion, so the library has no software double (docs/PRECISION.md)
# Floating-point rules of every profile (the same as the host's CMake build, docs/ECU.md): -ffp-contract=off (no
# fused multiply-add: the M4F has VFMA.F32, x86-64 SSE none without -march), no -ffast-math; the VFP rounds every
# single-precision operation, the software double is correctly rounded IEEE-754, so there is no excess precision.
# (target `df`: the DF objects alone, size only).
GEN     ?= $(abspath ../generated_c)
FIXED   ?= $(abspath ../codegen/c)
BUILD   ?= $(abspath ../build/ecu/$(PROFILE))
REPLAY  ?= $(BUILD)/replay_data.c
STACK   ?= 8192
PROFILE ?= ff
# the work budget resmpc_controller_init gives a controller: DF rounds / work (multiply-adds) per step (0: no limit)
BUDGET_ROUNDS ?= 0
BUDGET_WORK ?= 0
DAQP    ?= $(abspath ../build/daqp_sdist/daqp-0.11.0)

CROSS  ?= arm-none-eabi-
CC      = $(CROSS)gcc
AR      = $(CROSS)ar

ARCH    = -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
FP      = -ffp-contract=off
# OPT: optimisation flags of ours and DAQP (ecu/m4_profile.py adds -fno-inline, so static helpers keep their names)
OPT    ?= -Os
STRICT  = $(OPT) -std=c99 -pedantic -Wall -Wextra -Werror
CFLAGS  = $(ARCH) $(FP) $(STRICT) $(REAL_DEF) -ffunction-sections -fdata-sections -fstack-usage \
          -DRESMPC_BUDGET_ROUNDS=$(BUDGET_ROUNDS) -DRESMPC_BUDGET_WORK=$(BUDGET_WORK)
# libm: sqrt (resmpc_detector.c, resmpc_control.c); libc (newlib-nano): the memcpy/memset GCC emits, errno for sqrt;
# libgcc: the software double
LDLIBS  = -lm -lc -lgcc
LDFLAGS = $(ARCH) --specs=nano.specs -T ecu.ld -nostartfiles -Wl,--gc-sections -Wl,--defsym=ECU_STACK_SIZE=$(STACK) \
          -Wl,-Map=$(BUILD)/resmpc_ecu.map -Wl,--print-memory-usage

LIB_SRC = resmpc_data.c resmpc_clip.c resmpc_step.c resmpc_control.c resmpc_detector.c resmpc_layout.c
WITH_DF   = 0
# the real type: REAL_DEF for every object that includes resmpc.h, REAL_FLAGS for the library's (ours), DAQP_REAL for DAQP's
REAL_DEF   =
REAL_FLAGS =
DAQP_REAL  =
ifeq ($(PROFILE),df_f32)
REAL_DEF   = -DRESMPC_SINGLE_PRECISION
REAL_FLAGS = -fsingle-precision-constant -Wdouble-promotion -Wfloat-conversion
DAQP_REAL  = -DDAQP_SINGLE_PRECISION -fsingle-precision-constant
endif
ifeq ($(PROFILE),ff)
WITH_FF   = 1
LIB_SRC  += resmpc_ff.c resmpc_ff_data.c
DAQP_SRC  = daqp.c auxiliary.c factorization.c
DAQP_INC  = -isystem $(DAQP)/csrc/include
ifeq ($(wildcard $(DAQP)/csrc/src/daqp.c),)
$(error DAQP's C sources are not in $(DAQP)/csrc (profile ff): run `make daqp` at the top level, or PROFILE=n1)
endif
else ifneq ($(filter df df_f32,$(PROFILE)),)
WITH_FF   = 0
WITH_DF   = 1
LIB_SRC  += resmpc_df.c resmpc_df_data.c
DAQP_SRC  = daqp.c auxiliary.c factorization.c
DAQP_INC  = -isystem $(DAQP)/csrc/include
ifeq ($(wildcard $(DAQP)/csrc/src/daqp.c),)
$(error DAQP's C sources are not in $(DAQP)/csrc (profile df): run `make daqp` at the top level, or PROFILE=n1)
endif
else ifeq ($(PROFILE),n1)
WITH_FF   = 0
DAQP_SRC  =
DAQP_INC  =
else
$(error PROFILE must be ff, df, df_f32 or n1, got '$(PROFILE)')
endif
LIB_OBJ  = $(LIB_SRC:%.c=$(BUILD)/lib/%.o)
DAQP_OBJ = $(DAQP_SRC:%.c=$(BUILD)/daqp/%.o)
FW_OBJ   = $(BUILD)/fw/startup.o $(BUILD)/fw/semihost.o $(BUILD)/fw/main.o
GEN_H    = $(wildcard $(GEN)/*.h) $(wildcard $(FIXED)/*.h)
FW_H     = replay.h semihost.h startup.h
# DAQP is third-party: its own code without our warning flags (as cmake/daqp_ff.cmake)
DAQP_CFLAGS = $(ARCH) $(FP) $(OPT) -std=c99 -w $(DAQP_REAL) -ffunction-sections -fdata-sections -fstack-usage

.PHONY: all lib df clean FORCE
all: $(BUILD)/resmpc_ecu.elf
lib: $(BUILD)/libresmpc_ecu.a

# rewritten only when PROFILE or the budget changes: the objects depend on it
$(BUILD)/profile.txt: FORCE
	@mkdir -p $(@D)
	@echo '$(PROFILE) $(BUDGET_ROUNDS) $(BUDGET_WORK)' | cmp -s - $@ || echo '$(PROFILE) $(BUDGET_ROUNDS) $(BUDGET_WORK)' > $@

# generated data (GEN) and fixed C (FIXED): the same flags
$(BUILD)/lib/%.o: $(GEN)/%.c $(GEN_H) $(BUILD)/profile.txt
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(REAL_FLAGS) -DRESMPC_WITH_DF=$(WITH_DF) -DRESMPC_WITH_FF=$(WITH_FF) -I$(GEN) -I$(FIXED) $(DAQP_INC) -c $< -o $@

$(BUILD)/lib/%.o: $(FIXED)/%.c $(GEN_H) $(BUILD)/profile.txt
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(REAL_FLAGS) -DRESMPC_WITH_DF=$(WITH_DF) -DRESMPC_WITH_FF=$(WITH_FF) -I$(GEN) -I$(FIXED) $(DAQP_INC) -c $< -o $@

$(BUILD)/daqp/%.o: $(DAQP)/csrc/src/%.c $(BUILD)/profile.txt
	@mkdir -p $(@D)
	$(CC) $(DAQP_CFLAGS) -I$(DAQP)/csrc/include -c $< -o $@

$(BUILD)/libresmpc_ecu.a: $(LIB_OBJ) $(DAQP_OBJ)
	rm -f $@
	$(AR) rcs $@ $^

$(BUILD)/fw/%.o: %.c $(FW_H) $(GEN_H) $(BUILD)/profile.txt
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -I. -I$(GEN) -I$(FIXED) -c $< -o $@

$(BUILD)/fw/replay_data.o: $(REPLAY) replay.h
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -I. -c $< -o $@

$(BUILD)/resmpc_ecu.elf: $(FW_OBJ) $(BUILD)/fw/replay_data.o $(BUILD)/libresmpc_ecu.a ecu.ld
	$(CC) $(LDFLAGS) -o $@ $(FW_OBJ) $(BUILD)/fw/replay_data.o $(BUILD)/libresmpc_ecu.a $(LDLIBS)

# --- with the disturbance-feedback horizons: compile only (size report) -------------------------------
# Same split as cmake/df_cg.cmake: the constraint-generation solver ../codegen/c/resmpc_df.c, the generated
# tables resmpc_df_data.c and resmpc_step.c (RESMPC_WITH_DF=1) with the strict flags, DAQP's core with -w.
DF_C      = $(FIXED)
DF_OBJ    = $(BUILD)/df/gen/resmpc_df.o $(BUILD)/df/gen/resmpc_df_data.o $(BUILD)/df/gen/resmpc_step.o
DF_DAQP   = $(addprefix $(BUILD)/df/daqp/,daqp.o auxiliary.o factorization.o)
DF_INC    = -I$(GEN) -I$(DF_C) -isystem $(DAQP)/csrc/include

df: $(DF_OBJ) $(DF_DAQP)

$(BUILD)/df/gen/resmpc_df.o: $(DF_C)/resmpc_df.c $(DF_C)/resmpc_df.h $(GEN_H)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(DF_INC) -c $< -o $@

$(BUILD)/df/gen/%.o: $(GEN)/%.c $(GEN_H)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -DRESMPC_WITH_DF=1 -DRESMPC_WITH_FF=0 $(DF_INC) -c $< -o $@

$(BUILD)/df/gen/%.o: $(FIXED)/%.c $(GEN_H)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -DRESMPC_WITH_DF=1 -DRESMPC_WITH_FF=0 $(DF_INC) -c $< -o $@

$(BUILD)/df/daqp/%.o: $(DAQP)/csrc/src/%.c
	@mkdir -p $(@D)
	$(CC) $(DAQP_CFLAGS) -I$(DAQP)/csrc/include -c $< -o $@

clean:
	rm -rf $(BUILD)/lib $(BUILD)/daqp $(BUILD)/fw $(BUILD)/df $(BUILD)/libresmpc_ecu.a $(BUILD)/resmpc_ecu.elf \
	       $(BUILD)/resmpc_ecu.map $(BUILD)/profile.txt
