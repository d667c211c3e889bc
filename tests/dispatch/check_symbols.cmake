# dispatch_symbols: each per-level kernel object (src/dispatch/kernels.cpp compiled with that level's
# -march) defines code only inside its own instruction-set namespace, so the linker can never pick
# an AVX-512 copy of an inline function for code that runs on an SSE2 machine; and the objects use
# the registers their level allows (sse2: no ymm / zmm; avx2: no zmm; avx512: zmm present).
# -DNM= -DOBJDUMP= -DOBJECTS="sse2=a.o;avx2=b.o;..."
foreach(_entry IN LISTS OBJECTS)
  string(REGEX MATCH "^([a-z0-9_]+)=(.*)$" _ "${_entry}")
  set(_lvl "${CMAKE_MATCH_1}")
  set(_obj "${CMAKE_MATCH_2}")
  execute_process(COMMAND "${NM}" -C --defined-only "${_obj}" OUTPUT_VARIABLE _out RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "nm ${_obj} failed (${_rc})")
  endif()
  string(REPLACE "\n" ";" _lines "${_out}")
  set(_n 0)
  foreach(_l IN LISTS _lines)
    # Global, weak and unique symbols (T W V u B D R): what the linker may merge across objects.
    if(NOT _l MATCHES "^[0-9a-f]+ [TWVuBDRi] (.*)$")
      continue()
    endif()
    set(_sym "${CMAKE_MATCH_1}")
    math(EXPR _n "${_n} + 1")
    if(_sym MATCHES "::${_lvl}::" OR _sym STREQUAL "envmotion::nn::dispatch::levels::${_lvl}()" OR
       _sym STREQUAL "DW.ref.__gxx_personality_v0" OR _sym MATCHES "^xsimd::.*<xsimd::")
      continue()
    endif()
    # Run-time type information of a function type (clang's -fsanitize=function, part of
    # -fsanitize=undefined, emits it for indirect calls): data, the same bytes in every object.
    if(_sym MATCHES "^typeinfo (name )?for [^<]*\\(.*\\)$")
      continue()
    endif()
    message(FATAL_ERROR "${_lvl}: ${_obj} defines '${_sym}' outside the namespace of its instruction set "
                        "(an inline function compiled with -march for ${_lvl} that another object may use)")
  endforeach()
  execute_process(COMMAND "${OBJDUMP}" -d --no-show-raw-insn "${_obj}" OUTPUT_VARIABLE _asm RESULT_VARIABLE _rc)
  string(REGEX MATCHALL "%zmm" _z "${_asm}")
  string(REGEX MATCHALL "%ymm" _y "${_asm}")
  list(LENGTH _z _nz)
  list(LENGTH _y _ny)
  message(STATUS "${_lvl}: ${_n} global/weak symbols, all in ::${_lvl}::; ${_ny} ymm and ${_nz} zmm operands")
  if(_lvl STREQUAL "sse2" AND (_nz GREATER 0 OR _ny GREATER 0))
    message(FATAL_ERROR "sse2 kernels use AVX registers: the baseline level was compiled with wider flags")
  endif()
  if(_lvl STREQUAL "avx2" AND (_nz GREATER 0 OR _ny EQUAL 0))
    message(FATAL_ERROR "avx2 kernels: ${_ny} ymm, ${_nz} zmm operands (expected ymm only)")
  endif()
  if(_lvl STREQUAL "avx512" AND _nz EQUAL 0)
    message(FATAL_ERROR "avx512 kernels use no zmm register")
  endif()
endforeach()
