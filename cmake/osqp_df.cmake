# Disturbance-feedback solvers (N_t >= 2) on OSQP's embedded code -- owned by resmpc.codegen.df_osqp.
#
# Included by the top-level CMakeLists.txt (RESMPC_GENERATED_DIR set, before the library targets).
# At configure time it runs OSQP's own generator (third-party code, never committed) for every
# (q, N_t) listed as solvable in ${RESMPC_GENERATED_DIR}/resmpc_df_manifest.json, into
# ${CMAKE_BINARY_DIR}/osqp_df, and compiles OSQP's sources + workspaces as one object library
# with their own relaxed flags. Sets, per the top-level contract:
#   RESMPC_DF_SOURCES        our generated resmpc_df*.c (strict flags)
#   RESMPC_DF_EXTRA_SOURCES  $<TARGET_OBJECTS:resmpc_osqp_df> (OSQP, compiled once)
#   RESMPC_DF_INCLUDE_DIRS   generated dir + OSQP's public headers
#   RESMPC_DF_HEADERS        resmpc_df.h
#
#   RESMPC_DF_SETS    sets.json the generated_c was emitted from (default build/acc/sets.json)
#   RESMPC_PYTHON     python with resmpc + osqp installed (default .venv/bin/python)

set(RESMPC_DF_SETS "${CMAKE_CURRENT_SOURCE_DIR}/build/acc/sets.json" CACHE FILEPATH
    "sets.json that generated_c/resmpc_df* was emitted from")
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/.venv/bin/python")
  set(_resmpc_py_default "${CMAKE_CURRENT_SOURCE_DIR}/.venv/bin/python")
else()
  set(_resmpc_py_default "python3")
endif()
set(RESMPC_PYTHON "${_resmpc_py_default}" CACHE FILEPATH "python with resmpc and osqp")

set(_df_manifest "${RESMPC_GENERATED_DIR}/resmpc_df_manifest.json")
set(_df_out "${CMAKE_BINARY_DIR}/osqp_df")
if(NOT EXISTS "${_df_manifest}")
  message(FATAL_ERROR "osqp_df: ${_df_manifest} missing; run `python -m resmpc.codegen.df_osqp emit`")
endif()
set(_df_stamp "${_df_out}/workspaces.txt")
set(_df_regen TRUE)
if(EXISTS "${_df_stamp}" AND NOT "${_df_manifest}" IS_NEWER_THAN "${_df_stamp}"
   AND NOT "${RESMPC_DF_SETS}" IS_NEWER_THAN "${_df_stamp}")
  set(_df_regen FALSE)
endif()
if(_df_regen)
  message(STATUS "osqp_df: generating OSQP workspaces into ${_df_out}")
  execute_process(
    COMMAND "${RESMPC_PYTHON}" -m resmpc.codegen.df_osqp osqp --sets "${RESMPC_DF_SETS}"
            --manifest "${_df_manifest}" --out "${_df_out}"
    RESULT_VARIABLE _df_rc)
  if(NOT _df_rc EQUAL 0)
    message(FATAL_ERROR "osqp_df: OSQP code generation failed (${_df_rc})")
  endif()
endif()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${_df_manifest}" "${RESMPC_DF_SETS}")

file(STRINGS "${_df_stamp}" _df_workspaces)
file(GLOB _df_osqp_src "${_df_out}/src/*.c")
add_library(resmpc_osqp_df OBJECT ${_df_osqp_src} ${_df_workspaces})
target_include_directories(resmpc_osqp_df PRIVATE "${_df_out}/inc/public" "${_df_out}/inc/private" "${_df_out}")
set_target_properties(resmpc_osqp_df PROPERTIES POSITION_INDEPENDENT_CODE ON C_STANDARD 99)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # third-party code: its own relaxed warnings; large const-initialiser files compile faster at -O1
  target_compile_options(resmpc_osqp_df PRIVATE -w)
endif()

file(GLOB RESMPC_DF_SOURCES "${RESMPC_GENERATED_DIR}/resmpc_df*.c")
list(SORT RESMPC_DF_SOURCES)
set(RESMPC_DF_EXTRA_SOURCES $<TARGET_OBJECTS:resmpc_osqp_df>)
set(RESMPC_DF_INCLUDE_DIRS "${RESMPC_GENERATED_DIR}" "${_df_out}/inc/public")
set(RESMPC_DF_HEADERS "${RESMPC_GENERATED_DIR}/resmpc_df.h")
