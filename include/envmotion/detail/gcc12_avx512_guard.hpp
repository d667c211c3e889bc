// ENVMOTION_GCC12_AVX512_GUARD_BEGIN/END: silence GCC 12's false AVX-512 -W(maybe-)uninitialized around an include.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_DETAIL_GCC12_AVX512_GUARD_HPP
#define ENVMOTION_DETAIL_GCC12_AVX512_GUARD_HPP

// GCC 12 reports its own _mm512_undefined_* self-initialisation as -W(maybe-)uninitialized when
// xsimd's maths (exp, tanh) or Eigen's float GEMM packing and tanh/logistic kernels inline AVX-512
// intrinsics (GCC bug 105593, fixed in GCC 13). The warning is attributed to the intrinsic headers,
// so the pragma must be active where they are first parsed:
//
//     ENVMOTION_GCC12_AVX512_GUARD_BEGIN
//     #include <Eigen/Core>
//     ENVMOTION_GCC12_AVX512_GUARD_END
//
// Other compilers (and GCC 13+) see nothing. The one place for this workaround: xsimd is included
// through detail/xsimd_compat.hpp, Eigen by the train headers and the Simd kernels' users.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
#define ENVMOTION_GCC12_AVX512_GUARD_BEGIN                                               \
    _Pragma("GCC diagnostic push") _Pragma("GCC diagnostic ignored \"-Wuninitialized\"") \
        _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"")
#define ENVMOTION_GCC12_AVX512_GUARD_END _Pragma("GCC diagnostic pop")
#else
#define ENVMOTION_GCC12_AVX512_GUARD_BEGIN
#define ENVMOTION_GCC12_AVX512_GUARD_END
#endif

#endif
