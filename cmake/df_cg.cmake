# Disturbance-feedback horizons N_t >= 2 (the paper's method): the constraint-generation solver
# codegen/c/resmpc_df.c on DAQP's dual active-set core, compiled against the generated data
# ${RESMPC_GENERATED_DIR}/resmpc_df_data.c + resmpc_df_config.h (resmpc.codegen.df_tables).
#
# Included by the top-level CMakeLists.txt when RESMPC_WITH_DF is ON (RESMPC_GENERATED_DIR set, before
# the library targets). DAQP's C sources: the same PyPI source distribution as cmake/daqp_ff.cmake
# (`make daqp`, build/daqp_sdist/daqp-<version>, or -DRESMPC_DAQP_DIR=DIR); the static library
# resmpc_daqp is shared with the fixed-feedback module (created by whichever module comes first).
# Sets, per the top-level contract: RESMPC_DF_SOURCES, RESMPC_DF_INCLUDE_DIRS, RESMPC_DF_LINK_LIBRARIES.
# Its headers (resmpc_df.h, resmpc_df_config.h) are internal: not installed.

set(_df_data "${RESMPC_GENERATED_DIR}/resmpc_df_data.c")
set(_df_src "${RESMPC_FIXED_DIR}/resmpc_df.c")
if(NOT EXISTS "${_df_data}" OR NOT EXISTS "${RESMPC_GENERATED_DIR}/resmpc_df_config.h")
  message(FATAL_ERROR "resmpc: RESMPC_WITH_DF=ON but ${_df_data} (or resmpc_df_config.h) is missing; run "
          "`resmpc codegen --sets build/acc/sets.json --out ${RESMPC_GENERATED_DIR} --feedback full` "
          "(or `make codegen`), or configure with -DRESMPC_WITH_DF=OFF")
endif()
include("${CMAKE_CURRENT_LIST_DIR}/daqp.cmake")
resmpc_daqp_dir(_df_daqp_dir "0.11.0" "the DF solver" ", or configure with -DRESMPC_WITH_DF=OFF")
resmpc_daqp_library("${_df_daqp_dir}")
set(RESMPC_DF_SOURCES "${_df_src}" "${_df_data}")
set(RESMPC_DF_INCLUDE_DIRS "${RESMPC_FIXED_DIR}" "${RESMPC_GENERATED_DIR}")
set(RESMPC_DF_LINK_LIBRARIES resmpc_daqp)
