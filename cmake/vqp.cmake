# The exact N_t = 1 problem for more than one input (m > 1): codegen/c/resmpc_vqp.c, a small dense QP on
# DAQP's dual active-set core (tables in the generated resmpc_data.c, resmpc.offline.vqp_tables).
#
# Included by the top-level CMakeLists.txt after RESMPC_SOURCES is set. When the generated
# resmpc_config.h says RESMPC_HAVE_CLIP 0 (m > 1), appends resmpc_vqp.c to RESMPC_SOURCES and sets
# RESMPC_CORE_LINK_LIBRARIES to resmpc_daqp (cmake/daqp.cmake; DAQP's C sources from `make daqp`, or
# -DRESMPC_DAQP_DIR=DIR). m = 1 (the interval clip): nothing changes, the core needs no DAQP.
set(RESMPC_CORE_LINK_LIBRARIES "")
file(STRINGS "${RESMPC_GENERATED_DIR}/resmpc_config.h" _clip_line REGEX "#define RESMPC_HAVE_CLIP ")
if(_clip_line MATCHES "RESMPC_HAVE_CLIP 0")
  include("${CMAKE_CURRENT_LIST_DIR}/daqp.cmake")
  resmpc_daqp_dir(_vqp_daqp_dir "0.11.0" "this controller has more than one input, its N_t = 1 QP")
  resmpc_daqp_library("${_vqp_daqp_dir}")
  list(APPEND RESMPC_SOURCES "${RESMPC_FIXED_DIR}/resmpc_vqp.c")
  set(RESMPC_CORE_LINK_LIBRARIES resmpc_daqp)
  message(STATUS "resmpc: m > 1, N_t = 1 by the vertex QP on DAQP (${_vqp_daqp_dir})")
endif()
