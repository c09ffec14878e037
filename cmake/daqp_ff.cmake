# Fixed-feedback horizons N_t >= 2 (NOT IN THE PAPER, docs/FORMULATION.md §4 option) on DAQP -- owned by
# resmpc.codegen.ff_tables.
#
# Included by the top-level CMakeLists.txt unless RESMPC_WITH_FF is OFF (RESMPC_GENERATED_DIR set,
# before the library targets). DAQP's C sources are third-party and never committed: `make daqp`
# (part of `make setup`) downloads its PyPI source distribution, pinned and hash-checked, into
# build/daqp_sdist/daqp-<version>/; its csrc/ is compiled here as the separate static library
# resmpc_daqp (PIC, DAQP's own code without our strict flags). The version is the one the generated
# glue was written for (resmpc_ff_manifest.json "daqp_version").
#
#   RESMPC_WITH_FF   AUTO: ON exactly when ${RESMPC_GENERATED_DIR}/resmpc_ff_data.c exists and the DAQP
#                    sources are found (re-evaluated at each configure); the data without DAQP: OFF with a
#                    WARNING that names the dropped horizons; ON: error if either is missing
#   RESMPC_DAQP_DIR  the unpacked sdist (cache variable of CMakeLists.txt: build/daqp_sdist/daqp-<version> in
#                    the repository, ../daqp in an installed package, daqp/ in an exported folder)
#
# Sets: RESMPC_WITH_FF_ON, RESMPC_WITH_FF_VALUE (0/1), and when ON
#   RESMPC_FF_SOURCES        codegen/c/resmpc_ff.c (fixed glue) + resmpc_ff_data.c (generated tables): strict flags
#   RESMPC_FF_INCLUDE_DIRS   the generated dir and codegen/c
#   RESMPC_FF_LINK_LIBRARIES resmpc_daqp (its include dir comes with it, as a system include)
# Its headers (resmpc_ff.h, resmpc_ff_tables.h, resmpc_ff_config.h) are internal: not installed.
# and, with RESMPC_BUILD_TESTS, the timing loop resmpc_ff_time (tests/c/time_ff.c; not a test).

set(_ff_c "${RESMPC_GENERATED_DIR}/resmpc_ff_data.c")
set(_ff_manifest "${RESMPC_GENERATED_DIR}/resmpc_ff_manifest.json")
set(_daqp_version "0.11.0")
if(EXISTS "${_ff_manifest}")
  file(STRINGS "${_ff_manifest}" _daqp_line REGEX "\"daqp_version\"")
  string(REGEX MATCH "[0-9]+\\.[0-9]+(\\.[0-9]+)?" _daqp_v "${_daqp_line}")
  if(_daqp_v)
    set(_daqp_version "${_daqp_v}")
  endif()
endif()
if(RESMPC_DAQP_DIR)
  set(_daqp_dir "${RESMPC_DAQP_DIR}")
else()
  set(_daqp_dir "${CMAKE_CURRENT_SOURCE_DIR}/build/daqp_sdist/daqp-${_daqp_version}")
endif()
set(_daqp_found OFF)
if(EXISTS "${_daqp_dir}/csrc/src/daqp.c" AND EXISTS "${_daqp_dir}/csrc/include/daqp.h")
  set(_daqp_found ON)
endif()

set(RESMPC_WITH_FF_ON OFF)
if(RESMPC_WITH_FF STREQUAL "AUTO")
  if(EXISTS "${_ff_c}" AND _daqp_found)
    set(RESMPC_WITH_FF_ON ON)
  elseif(EXISTS "${_ff_c}")
    # never a silent drop: the generated folder has fixed-feedback data that this build will not compile
    message(WARNING "resmpc: RESMPC_WITH_FF=AUTO: ${_ff_c} is generated but DAQP ${_daqp_version}'s C sources "
            "are not in ${_daqp_dir}, so the fixed-feedback horizons are NOT compiled (resmpc_has_ff() = 0). "
            "Run `make daqp` or set -DRESMPC_DAQP_DIR=DIR to compile them; -DRESMPC_WITH_FF=ON makes this an "
            "error, -DRESMPC_WITH_FF=OFF drops them on purpose.")
  endif()
elseif(RESMPC_WITH_FF)
  if(NOT EXISTS "${_ff_c}")
    message(FATAL_ERROR "resmpc: RESMPC_WITH_FF=ON but ${_ff_c} is missing; run "
            "`resmpc codegen --feedback fixed --sets build/acc/sets.json --out ${RESMPC_GENERATED_DIR}` "
            "(or `make codegen`), or configure with -DRESMPC_WITH_FF=OFF")
  endif()
  if(NOT _daqp_found)
    message(FATAL_ERROR "resmpc: RESMPC_WITH_FF=ON but DAQP ${_daqp_version}'s C sources are not in ${_daqp_dir} "
            "(csrc/src/daqp.c, csrc/include/daqp.h); run `make daqp` (pip download daqp==${_daqp_version} "
            "--no-binary daqp --no-deps -d build/daqp_sdist, then unpack), set -DRESMPC_DAQP_DIR=DIR, "
            "or configure with -DRESMPC_WITH_FF=OFF")
  endif()
  set(RESMPC_WITH_FF_ON ON)
endif()

set(RESMPC_FF_SOURCES "")
set(RESMPC_FF_INCLUDE_DIRS "")
set(RESMPC_FF_LINK_LIBRARIES "")
if(RESMPC_WITH_FF_ON)
  set(RESMPC_WITH_FF_VALUE 1)
  include("${CMAKE_CURRENT_LIST_DIR}/daqp.cmake")
  resmpc_daqp_library("${_daqp_dir}")
  set(RESMPC_FF_SOURCES "${RESMPC_FIXED_DIR}/resmpc_ff.c" "${_ff_c}")
  set(RESMPC_FF_INCLUDE_DIRS "${RESMPC_GENERATED_DIR}" "${RESMPC_FIXED_DIR}")
  set(RESMPC_FF_LINK_LIBRARIES resmpc_daqp)
  if(RESMPC_BUILD_TESTS)
    add_executable(resmpc_ff_time tests/c/time_ff.c)
    target_link_libraries(resmpc_ff_time PRIVATE resmpc_static)
    target_include_directories(resmpc_ff_time PRIVATE ${RESMPC_FF_INCLUDE_DIRS})
    set_target_properties(resmpc_ff_time PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
  endif()
else()
  set(RESMPC_WITH_FF_VALUE 0)
endif()
message(STATUS "resmpc: RESMPC_WITH_FF=${RESMPC_WITH_FF_VALUE} (DAQP ${_daqp_version} at ${_daqp_dir}: ${_daqp_found})")
