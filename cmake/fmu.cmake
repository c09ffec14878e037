# FMI 2.0 co-simulation binary of the controller (resmpc.codegen.fmu, `resmpc fmu`): a loadable module named
# after the FMU's model identifier (RESMPC_FMU_NAME), holding the FMI wrapper (codegen/fmi/resmpc_fmi2.c) and
# the same sources, flags and definitions as lib<prefix>.so, so it computes the same inputs bit for bit.
# Included by CMakeLists.txt after the library targets when RESMPC_FMU_NAME is set. Needs:
#   RESMPC_FMU_SOURCE       the wrapper (codegen/fmi/resmpc_fmi2.c)
#   RESMPC_FMU_INCLUDE_DIR  the folder of resmpc_fmu.h (value references, GUID, tau; written by resmpc.codegen.fmu)
#   RESMPC_FMI2_INCLUDE_DIR the standard's headers fmi2Functions.h, fmi2FunctionTypes.h, fmi2TypesPlatform.h
#                           (third-party: taken from a package at build time, never committed)
# Only the fmi2* functions are exported (a version script where the linker is GNU's), so several FMUs, or an
# FMU beside lib<prefix>.so, can live in one process.
foreach(_v RESMPC_FMU_SOURCE RESMPC_FMU_INCLUDE_DIR RESMPC_FMI2_INCLUDE_DIR)
  if(NOT ${_v})
    message(FATAL_ERROR "resmpc: RESMPC_FMU_NAME is set but ${_v} is not")
  endif()
endforeach()
foreach(_f "${RESMPC_FMU_SOURCE}" "${RESMPC_FMU_INCLUDE_DIR}/resmpc_fmu.h" "${RESMPC_FMI2_INCLUDE_DIR}/fmi2Functions.h"
        "${RESMPC_FMI2_INCLUDE_DIR}/fmi2FunctionTypes.h" "${RESMPC_FMI2_INCLUDE_DIR}/fmi2TypesPlatform.h")
  if(NOT EXISTS "${_f}")
    message(FATAL_ERROR "resmpc: the FMU needs ${_f}, which does not exist")
  endif()
endforeach()
add_library(resmpc_fmu MODULE "${RESMPC_FMU_SOURCE}" ${RESMPC_SOURCES} ${RESMPC_DF_SOURCES} ${RESMPC_DF_EXTRA_SOURCES}
            ${RESMPC_FF_SOURCES})
set_target_properties(resmpc_fmu PROPERTIES OUTPUT_NAME "${RESMPC_FMU_NAME}" PREFIX "" POSITION_INDEPENDENT_CODE ON
                      C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(APPLE)
  set_target_properties(resmpc_fmu PROPERTIES SUFFIX ".dylib")
endif()
set_source_files_properties("${RESMPC_FMU_SOURCE}" PROPERTIES COMPILE_OPTIONS "${RESMPC_STRICT_FLAGS}")
target_include_directories(resmpc_fmu PRIVATE "${RESMPC_GENERATED_DIR}" "${RESMPC_FIXED_DIR}" "${RESMPC_FMU_INCLUDE_DIR}"
                           ${RESMPC_DF_INCLUDE_DIRS} ${RESMPC_FF_INCLUDE_DIRS})
target_include_directories(resmpc_fmu SYSTEM PRIVATE "${RESMPC_FMI2_INCLUDE_DIR}")
target_compile_definitions(resmpc_fmu PRIVATE ${RESMPC_REAL_DEFINITIONS} RESMPC_WITH_DF=${RESMPC_WITH_DF_VALUE} ${RESMPC_DF_DEFINITIONS}
                           RESMPC_WITH_FF=${RESMPC_WITH_FF_VALUE} RESMPC_BUDGET_ROUNDS=${RESMPC_BUDGET_ROUNDS}
                           RESMPC_BUDGET_WORK=${RESMPC_BUDGET_WORK})
foreach(_libs RESMPC_FF_LINK_LIBRARIES RESMPC_CORE_LINK_LIBRARIES RESMPC_DF_LINK_LIBRARIES)
  if(${_libs})
    target_link_libraries(resmpc_fmu PRIVATE ${${_libs}})
  endif()
endforeach()
if(UNIX)
  target_link_libraries(resmpc_fmu PRIVATE m)
endif()
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang" AND NOT APPLE AND NOT WIN32)
  target_link_options(resmpc_fmu PRIVATE "LINKER:--version-script=${CMAKE_CURRENT_LIST_DIR}/fmu.map")
  set_property(TARGET resmpc_fmu APPEND PROPERTY LINK_DEPENDS "${CMAKE_CURRENT_LIST_DIR}/fmu.map")
endif()
message(STATUS "resmpc: FMU binary ${RESMPC_FMU_NAME} (FMI 2.0 co-simulation)")
