# DAQP's dual active-set core as the static library resmpc_daqp, shared by the fixed-feedback
# (cmake/daqp_ff.cmake) and disturbance-feedback (cmake/df_cg.cmake) modules: whichever comes first
# creates it. DAQP's C sources are third-party and never committed: `make daqp` (part of `make setup`)
# downloads its PyPI source distribution, pinned and hash-checked, into build/daqp_sdist/daqp-<version>/.
#
#   resmpc_daqp_library(DIR)   add the target from DIR/csrc (PIC, DAQP's own code without our strict
#                              flags; its include dir comes with it as a system include)
#   resmpc_daqp_dir(VAR VERSION WHAT [ALTERNATIVE])
#                              VAR <- RESMPC_DAQP_DIR or build/daqp_sdist/daqp-VERSION; a configure error
#                              naming WHAT (and the ALTERNATIVE) when DAQP's C sources are not there
get_filename_component(RESMPC_SOURCE_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)
function(resmpc_daqp_dir var version what)
  if(RESMPC_DAQP_DIR)
    set(_dir "${RESMPC_DAQP_DIR}")
  else()
    set(_dir "${RESMPC_SOURCE_ROOT}/build/daqp_sdist/daqp-${version}")
  endif()
  if(NOT EXISTS "${_dir}/csrc/src/daqp.c" OR NOT EXISTS "${_dir}/csrc/include/daqp.h")
    message(FATAL_ERROR "resmpc: ${what} needs DAQP ${version}'s C sources in ${_dir} "
            "(`make daqp`, or -DRESMPC_DAQP_DIR=DIR${ARGN})")
  endif()
  set(${var} "${_dir}" PARENT_SCOPE)
endfunction()

function(resmpc_daqp_library dir)
  if(TARGET resmpc_daqp)
    return()
  endif()
  file(GLOB _src "${dir}/csrc/src/*.c")
  list(SORT _src)
  add_library(resmpc_daqp STATIC ${_src})
  target_include_directories(resmpc_daqp SYSTEM PUBLIC "$<BUILD_INTERFACE:${dir}/csrc/include>")
  set_target_properties(resmpc_daqp PROPERTIES POSITION_INDEPENDENT_CODE ON C_STANDARD 99 EXPORT_NAME daqp)
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(resmpc_daqp PRIVATE -w ${RESMPC_FP_FLAGS})   # third-party code: its own warnings are not ours
  endif()
  if(RESMPC_SINGLE_PRECISION)
    target_compile_definitions(resmpc_daqp PUBLIC DAQP_SINGLE_PRECISION)   # c_float = float (resmpc_real.h)
    # its unsuffixed literals as float constants too, so DAQP computes in float only (no promotion to double)
    target_compile_options(resmpc_daqp PRIVATE -fsingle-precision-constant)
  endif()
  if(UNIX)
    target_link_libraries(resmpc_daqp PRIVATE m)
  endif()
  # libresmpc.a links it (only daqp.o, auxiliary.o, factorization.o are pulled: no malloc, no stdio)
  install(TARGETS resmpc_daqp EXPORT resmpcTargets ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}")
endfunction()
