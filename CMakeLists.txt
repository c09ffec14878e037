# ResMPC embedded controller: libresmpc.so (ctypes) and libresmpc.a (ECU) from the fixed C in
# codegen/c/ and the generated data in generated_c/ (`resmpc codegen`), C unit tests (ctest),
# install + package config.
#
#   cmake -S . -B build/c [-DRESMPC_GENERATED_DIR=DIR] [-DRESMPC_WITH_DF=ON|OFF] && cmake --build build/c
#
# RESMPC_BUDGET_ROUNDS / RESMPC_BUDGET_WORK (default 0 = no limit): the work budget resmpc_controller_init
# gives a controller (resmpc_budget in resmpc.h: DF rounds / work per step).
#
# RESMPC_WITH_DF (AUTO = ON when ${RESMPC_GENERATED_DIR}/resmpc_df_data.c exists; ON; OFF): compile the
# disturbance-feedback solvers (N_t >= 2, resmpc_df_solve). OFF: resmpc_solve returns
# RESMPC_ERR_BAD_HORIZON for n_t >= 2 and resmpc_step uses N_t = 1 only (a build
# configuration, reported by resmpc_has_df()).
#
# Contract with cmake/df_cg.cmake (owned by the DF solver; included only when
# RESMPC_WITH_DF is ON, before the library targets exist, with RESMPC_GENERATED_DIR set).
# It may set:
#   RESMPC_DF_SOURCES        our-style C sources (e.g. resmpc_df.c): built with the strict flags
#   RESMPC_DF_EXTRA_SOURCES  third-party sources: built without the strict flags
#   RESMPC_DF_INCLUDE_DIRS   private include directories of those sources
#   RESMPC_DF_DEFINITIONS    private compile definitions
#   RESMPC_DF_LINK_LIBRARIES libraries to link (targets must be installable/exportable)
# Its headers (resmpc_df.h, resmpc_df_config.h) are internal: not installed (RESMPC_PUBLIC_HEADERS below).
# (DAQP comes as the library resmpc_daqp, shared with cmake/daqp_ff.cmake.)
cmake_minimum_required(VERSION 3.16)
project(resmpc VERSION 0.1.0 LANGUAGES C)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type (default Release: -O3)" FORCE)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# The same project builds from three places; their layouts (the defaults below; resmpc.codegen.build passes
# every folder explicitly):
#   the repository        codegen/c/, generated_c/, build/daqp_sdist/daqp-<version>/ (`make daqp`), tests/c/
#   an installed package  <site-packages>/resmpc/codegen/cmake_project/ (this file), ../c/, ../daqp/
#   an exported folder    (resmpc.codegen.build.export_project) c/, generated_c/, daqp/ + resmpc_export.cmake,
#                         which presets the cache variables of this folder (read first; -D still wins)
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/resmpc_export.cmake")
  include("${CMAKE_CURRENT_SOURCE_DIR}/resmpc_export.cmake")
endif()
set(_fixed_default "${CMAKE_CURRENT_SOURCE_DIR}/codegen/c")
foreach(_d "${CMAKE_CURRENT_SOURCE_DIR}/codegen/c" "${CMAKE_CURRENT_SOURCE_DIR}/c" "${CMAKE_CURRENT_SOURCE_DIR}/../c")
  if(EXISTS "${_d}/resmpc.h")
    get_filename_component(_fixed_default "${_d}" ABSOLUTE)
    break()
  endif()
endforeach()
# DAQP's C sources (the folder holding csrc/): the pinned PyPI sdist of `make daqp`, the installed package's
# copy (fetched and hash-checked by the install) or the exported folder's daqp/
set(_daqp_default "${CMAKE_CURRENT_SOURCE_DIR}/build/daqp_sdist/daqp-0.11.0")
foreach(_d "${CMAKE_CURRENT_SOURCE_DIR}/build/daqp_sdist/daqp-0.11.0" "${CMAKE_CURRENT_SOURCE_DIR}/../daqp"
        "${CMAKE_CURRENT_SOURCE_DIR}/daqp")
  if(EXISTS "${_d}/csrc/src/daqp.c")
    get_filename_component(_daqp_default "${_d}" ABSOLUTE)
    break()
  endif()
endforeach()
set(RESMPC_DAQP_DIR "${_daqp_default}" CACHE PATH "DAQP's unpacked sources (the folder holding csrc/)")

set(RESMPC_GENERATED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/generated_c" CACHE PATH
    "directory of the generated C sources (resmpc codegen --out DIR)")
# AUTO (default): ON exactly when the DF solver's sources exist, re-evaluated at every configure
set(RESMPC_WITH_DF AUTO CACHE STRING "compile the disturbance-feedback horizons N_t >= 2: AUTO, ON or OFF")
set_property(CACHE RESMPC_WITH_DF PROPERTY STRINGS AUTO ON OFF)
if(RESMPC_WITH_DF STREQUAL "AUTO")
  if(EXISTS "${RESMPC_GENERATED_DIR}/resmpc_df_data.c")
    set(RESMPC_WITH_DF_ON ON)
  else()
    set(RESMPC_WITH_DF_ON OFF)
  endif()
elseif(RESMPC_WITH_DF)
  set(RESMPC_WITH_DF_ON ON)
else()
  set(RESMPC_WITH_DF_ON OFF)
endif()
# the C unit tests exist in the repository only (default OFF elsewhere; ON there is an error)
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/tests/c/test_resmpc.c")
  option(RESMPC_BUILD_TESTS "build the C unit tests (ctest)" ON)
else()
  option(RESMPC_BUILD_TESTS "build the C unit tests (ctest)" OFF)
  if(RESMPC_BUILD_TESTS)
    message(FATAL_ERROR "resmpc: RESMPC_BUILD_TESTS=ON but ${CMAKE_CURRENT_SOURCE_DIR}/tests/c does not exist "
            "(the C unit tests are in the repository only); configure with -DRESMPC_BUILD_TESTS=OFF")
  endif()
endif()
set(RESMPC_BUDGET_ROUNDS 0 CACHE STRING "resmpc_controller_init's budget: DF rounds per step (0: no limit)")
set(RESMPC_BUDGET_WORK 0 CACHE STRING "resmpc_controller_init's budget: work (multiply-adds) per step (0: no limit)")
foreach(_b RESMPC_BUDGET_ROUNDS RESMPC_BUDGET_WORK)
  if(NOT "${${_b}}" MATCHES "^[0-9]+$")
    message(FATAL_ERROR "${_b} must be a non-negative integer, got '${${_b}}'")
  endif()
endforeach()

# The fixed C (codegen/c/: API header, status/flag logic, clip, step, control, layout) is compiled
# directly from the source tree (or an installed resmpc package's codegen/c) against the generated
# data of one controller in RESMPC_GENERATED_DIR (configuration headers and const tables only).
set(RESMPC_FIXED_DIR "${_fixed_default}" CACHE PATH
    "directory of the fixed C sources (codegen/c of the repository or of the installed resmpc package)")
set(RESMPC_GEN_FILES resmpc_config.h resmpc_status.h resmpc_prefix.h resmpc_data.c)
foreach(_f IN LISTS RESMPC_GEN_FILES)
  if(NOT EXISTS "${RESMPC_GENERATED_DIR}/${_f}")
    message(FATAL_ERROR "resmpc: ${RESMPC_GENERATED_DIR}/${_f} is missing; run "
            "`resmpc codegen --sets build/acc/sets.json --out ${RESMPC_GENERATED_DIR}` (or `make codegen`)")
  endif()
endforeach()
# the library is named after the controller's symbol prefix (`resmpc codegen --prefix NAME`: libNAME)
file(STRINGS "${RESMPC_GENERATED_DIR}/resmpc_prefix.h" _prefix_line REGEX "#define RESMPC_PREFIX_NAME")
string(REGEX MATCH "\"([a-z0-9_]+)\"" _m "${_prefix_line}")
set(RESMPC_PREFIX "${CMAKE_MATCH_1}")
if(NOT RESMPC_PREFIX)
  message(FATAL_ERROR "resmpc: no RESMPC_PREFIX_NAME in ${RESMPC_GENERATED_DIR}/resmpc_prefix.h")
endif()
set(RESMPC_SOURCES
    "${RESMPC_GENERATED_DIR}/resmpc_data.c"
    "${RESMPC_FIXED_DIR}/resmpc_clip.c"
    "${RESMPC_FIXED_DIR}/resmpc_step.c"
    "${RESMPC_FIXED_DIR}/resmpc_control.c"
    "${RESMPC_FIXED_DIR}/resmpc_detector.c"
    "${RESMPC_FIXED_DIR}/resmpc_layout.c")
set(RESMPC_INCLUDE_DIRS "${RESMPC_GENERATED_DIR}" "${RESMPC_FIXED_DIR}")
# m > 1: the N_t = 1 vertex QP on DAQP (appends resmpc_vqp.c, sets RESMPC_CORE_LINK_LIBRARIES)
include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/vqp.cmake")
# The headers `cmake --install` puts in include/resmpc/: what a firmware caller needs to declare, own and run a
# controller (resmpc.h and the headers it includes: the generated resmpc_config.h, resmpc_status.h, resmpc_prefix.h
# and resmpc_df_warm.h, the cut pool inside resmpc_controller), plus resmpc_data.h, the declarations of the
# generated tables (resmpc_certified, resmpc_dimensions, resmpc_sets_fingerprint, ...: which q a caller of
# resmpc_solve / resmpc_step may pass). Every other header is internal and not installed: the detector
# (resmpc_detector.h), the solvers (resmpc_df.h, resmpc_ff.h, resmpc_ff_tables.h, resmpc_daqp_ws.h) and their
# generated configurations (resmpc_df_config.h, resmpc_ff_config.h); docs/C_API.md.
set(RESMPC_PUBLIC_HEADERS "${RESMPC_FIXED_DIR}/resmpc.h" "${RESMPC_FIXED_DIR}/resmpc_data.h" "${RESMPC_FIXED_DIR}/resmpc_df_warm.h"
    "${RESMPC_FIXED_DIR}/resmpc_real.h"
    "${RESMPC_GENERATED_DIR}/resmpc_config.h" "${RESMPC_GENERATED_DIR}/resmpc_status.h"
    "${RESMPC_GENERATED_DIR}/resmpc_prefix.h")

# RESMPC_SINGLE_PRECISION (default OFF): resmpc_real = float in the fixed C, the generated tables, the public structs
# and DAQP (DAQP_SINGLE_PRECISION: its c_float); docs/PRECISION.md. A public definition: whoever includes resmpc.h
# through the CMake targets gets the same type. Needs GCC: -fsingle-precision-constant makes every unsuffixed
# literal of our sources a float constant, so nothing is promoted to double (-Wdouble-promotion -Wfloat-conversion
# check it).
option(RESMPC_SINGLE_PRECISION "resmpc_real = float (and DAQP's c_float): the single-precision build" OFF)
# Floating-point rules of every build (host and ECU alike, docs/ECU.md): no contraction of a * b + c into a fused
# multiply-add (-ffp-contract=off; GCC's default for gnu99, which CMake's C_EXTENSIONS selects, is "fast"), no
# excess precision (x86-64 SSE and the Cortex-M4F VFP round every operation to its type), no -ffast-math.
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(RESMPC_FP_FLAGS -ffp-contract=off)
else()
  set(RESMPC_FP_FLAGS "")
endif()
if(RESMPC_SINGLE_PRECISION)
  if(NOT CMAKE_C_COMPILER_ID STREQUAL "GNU")
    message(FATAL_ERROR "resmpc: RESMPC_SINGLE_PRECISION=ON needs GCC (-fsingle-precision-constant), "
            "the C compiler is ${CMAKE_C_COMPILER_ID}")
  endif()
  set(RESMPC_REAL_DEFINITIONS RESMPC_SINGLE_PRECISION DAQP_SINGLE_PRECISION)
  set(RESMPC_REAL_FLAGS -fsingle-precision-constant -Wdouble-promotion -Wfloat-conversion)
else()
  set(RESMPC_REAL_DEFINITIONS "")
  set(RESMPC_REAL_FLAGS "")
endif()
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  set(RESMPC_STRICT_FLAGS -std=c99 -pedantic -Wall -Wextra -Werror ${RESMPC_FP_FLAGS} ${RESMPC_REAL_FLAGS})
else()
  set(RESMPC_STRICT_FLAGS "")
endif()

set(RESMPC_DF_SOURCES "")
set(RESMPC_DF_EXTRA_SOURCES "")
set(RESMPC_DF_INCLUDE_DIRS "")
set(RESMPC_DF_DEFINITIONS "")
set(RESMPC_DF_LINK_LIBRARIES "")
if(RESMPC_WITH_DF_ON)
  include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/df_cg.cmake")
  set(RESMPC_WITH_DF_VALUE 1)
  # the DF solver calls sqrt: libm where it is a separate library (our own sources need none)
  find_library(RESMPC_MATH_LIBRARY m)
  if(RESMPC_MATH_LIBRARY)
    list(APPEND RESMPC_DF_LINK_LIBRARIES m)
  endif()
else()
  set(RESMPC_WITH_DF_VALUE 0)
endif()
message(STATUS "resmpc: generated sources ${RESMPC_GENERATED_DIR}, RESMPC_WITH_DF=${RESMPC_WITH_DF_VALUE}")

# Fixed-feedback horizons N_t >= 2 on DAQP (NOT IN THE PAPER; cmake/daqp_ff.cmake, owned by the FF solver):
# RESMPC_WITH_FF = AUTO (default: ON when resmpc_ff_data.c is generated and DAQP's sources are in
# RESMPC_DAQP_DIR; generated data without DAQP: OFF with a WARNING naming what is dropped) | ON (error when
# either is missing) | OFF. resmpc.codegen.build never uses AUTO: it passes ON/OFF and fails when a
# requested kind cannot be built. Compiles resmpc_ff_solve into the libraries and defines
# RESMPC_WITH_FF=0/1 for our sources; the module sets RESMPC_FF_SOURCES, RESMPC_FF_INCLUDE_DIRS,
# RESMPC_FF_LINK_LIBRARIES (its headers are internal, not installed).
set(RESMPC_WITH_FF AUTO CACHE STRING "compile the fixed-feedback horizons (DAQP): AUTO, ON or OFF")
set_property(CACHE RESMPC_WITH_FF PROPERTY STRINGS AUTO ON OFF)
set(RESMPC_WITH_FF_VALUE 0)
set(RESMPC_FF_SOURCES "")
set(RESMPC_FF_INCLUDE_DIRS "")
set(RESMPC_FF_LINK_LIBRARIES "")
if((RESMPC_WITH_FF STREQUAL "AUTO" OR RESMPC_WITH_FF) AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/cmake/daqp_ff.cmake")
  include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/daqp_ff.cmake")
endif()

if(RESMPC_SINGLE_PRECISION AND (RESMPC_WITH_FF_VALUE OR RESMPC_CORE_LINK_LIBRARIES))
  message(FATAL_ERROR "resmpc: RESMPC_SINGLE_PRECISION covers the N_t = 1 interval clip and the disturbance-feedback "
          "horizons only (docs/PRECISION.md): configure with -DRESMPC_WITH_FF=OFF (and a single-input controller)")
endif()
# strict flags on our sources only (third-party sources keep their flags)
set_source_files_properties(${RESMPC_SOURCES} ${RESMPC_DF_SOURCES} ${RESMPC_FF_SOURCES} PROPERTIES COMPILE_OPTIONS "${RESMPC_STRICT_FLAGS}")

set(RESMPC_INSTALL_INCLUDEDIR "${CMAKE_INSTALL_INCLUDEDIR}/resmpc")
foreach(_kind shared static)
  string(TOUPPER "${_kind}" _KIND)
  set(_t "resmpc_${_kind}")
  add_library(${_t} ${_KIND} ${RESMPC_SOURCES} ${RESMPC_DF_SOURCES} ${RESMPC_DF_EXTRA_SOURCES} ${RESMPC_FF_SOURCES})
  set_target_properties(${_t} PROPERTIES OUTPUT_NAME ${RESMPC_PREFIX} EXPORT_NAME ${_kind} C_STANDARD 99
                        C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_include_directories(${_t} PUBLIC
      "$<BUILD_INTERFACE:${RESMPC_GENERATED_DIR}>" "$<BUILD_INTERFACE:${RESMPC_FIXED_DIR}>"
      "$<INSTALL_INTERFACE:${RESMPC_INSTALL_INCLUDEDIR}>")
  target_include_directories(${_t} PRIVATE ${RESMPC_DF_INCLUDE_DIRS} ${RESMPC_FF_INCLUDE_DIRS})
  if(RESMPC_REAL_DEFINITIONS)
    target_compile_definitions(${_t} PUBLIC ${RESMPC_REAL_DEFINITIONS})
  endif()
  target_compile_definitions(${_t} PRIVATE RESMPC_WITH_DF=${RESMPC_WITH_DF_VALUE} ${RESMPC_DF_DEFINITIONS}
                             RESMPC_WITH_FF=${RESMPC_WITH_FF_VALUE} RESMPC_BUDGET_ROUNDS=${RESMPC_BUDGET_ROUNDS}
                             RESMPC_BUDGET_WORK=${RESMPC_BUDGET_WORK})
  if(RESMPC_FF_LINK_LIBRARIES)
    target_link_libraries(${_t} PRIVATE ${RESMPC_FF_LINK_LIBRARIES})
  endif()
  if(RESMPC_CORE_LINK_LIBRARIES)
    target_link_libraries(${_t} PRIVATE ${RESMPC_CORE_LINK_LIBRARIES})
  endif()
  if(RESMPC_DF_LINK_LIBRARIES)
    target_link_libraries(${_t} PRIVATE ${RESMPC_DF_LINK_LIBRARIES})
  endif()
  if(UNIX)
    target_link_libraries(${_t} PUBLIC m)     # sqrt (resmpc_detector.c, resmpc_control.c)
  endif()
endforeach()
set_target_properties(resmpc_shared PROPERTIES POSITION_INDEPENDENT_CODE ON)   # the static one: plain (ECU)
add_library(resmpc::shared ALIAS resmpc_shared)
add_library(resmpc::static ALIAS resmpc_static)

# The FMI 2.0 co-simulation binary of this controller (cmake/fmu.cmake; resmpc.codegen.fmu, `resmpc fmu`, passes
# RESMPC_FMU_NAME = the FMU's model identifier with RESMPC_FMU_SOURCE, RESMPC_FMU_INCLUDE_DIR and
# RESMPC_FMI2_INCLUDE_DIR): not configured unless RESMPC_FMU_NAME is set
set(RESMPC_FMU_NAME "" CACHE STRING "FMU model identifier: also build the FMI 2.0 co-simulation binary (target resmpc_fmu)")
if(RESMPC_FMU_NAME)
  include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/fmu.cmake")
endif()

if(RESMPC_BUILD_TESTS AND RESMPC_SINGLE_PRECISION)
  message(FATAL_ERROR "resmpc: the C unit tests (RESMPC_BUILD_TESTS) are written for the double build; configure the "
          "single-precision build with -DRESMPC_BUILD_TESTS=OFF (its tests: tests/c/test_c_f32.py)")
endif()
if(RESMPC_BUILD_TESTS)
  enable_testing()
  set(_test_flags -Wall -Wextra -Werror)
  add_executable(resmpc_ctest tests/c/test_resmpc.c)
  target_link_libraries(resmpc_ctest PRIVATE resmpc_static)
  target_compile_options(resmpc_ctest PRIVATE ${_test_flags})
  set_target_properties(resmpc_ctest PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
  add_test(NAME resmpc_ctest COMMAND resmpc_ctest)

  # the step/solve dispatch against a scripted DF solver (independent of the real one)
  add_executable(resmpc_ctest_mockdf tests/c/test_step_mockdf.c tests/c/mock_df.c ${RESMPC_SOURCES})
  target_include_directories(resmpc_ctest_mockdf PRIVATE tests/c/mock tests/c ${RESMPC_INCLUDE_DIRS})
  target_compile_definitions(resmpc_ctest_mockdf PRIVATE RESMPC_WITH_DF=1)
  if(RESMPC_CORE_LINK_LIBRARIES)
    target_link_libraries(resmpc_ctest_mockdf PRIVATE ${RESMPC_CORE_LINK_LIBRARIES})
  endif()
  if(UNIX)
    target_link_libraries(resmpc_ctest_mockdf PRIVATE m)
  endif()
  target_compile_options(resmpc_ctest_mockdf PRIVATE ${_test_flags})
  set_target_properties(resmpc_ctest_mockdf PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
  add_test(NAME resmpc_ctest_mockdf COMMAND resmpc_ctest_mockdf)

  # timing loop (not a test): build/c/resmpc_ctime
  add_executable(resmpc_ctime tests/c/time_clip.c)
  target_link_libraries(resmpc_ctime PRIVATE resmpc_static)
  set_target_properties(resmpc_ctime PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
endif()

install(TARGETS resmpc_shared resmpc_static EXPORT resmpcTargets
        LIBRARY DESTINATION "${CMAKE_INSTALL_LIBDIR}"
        ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}"
        RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}"
        INCLUDES DESTINATION "${RESMPC_INSTALL_INCLUDEDIR}")
install(FILES ${RESMPC_PUBLIC_HEADERS} DESTINATION "${RESMPC_INSTALL_INCLUDEDIR}")
set(_cfgdir "${CMAKE_INSTALL_LIBDIR}/cmake/resmpc")
install(EXPORT resmpcTargets NAMESPACE resmpc:: DESTINATION "${_cfgdir}" FILE resmpcTargets.cmake)
configure_package_config_file(cmake/resmpcConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/resmpcConfig.cmake"
                              INSTALL_DESTINATION "${_cfgdir}" PATH_VARS RESMPC_INSTALL_INCLUDEDIR)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/resmpcConfigVersion.cmake"
                                 VERSION "${PROJECT_VERSION}" COMPATIBILITY SameMajorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/resmpcConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/resmpcConfigVersion.cmake"
        DESTINATION "${_cfgdir}")
