// The one place envmotion touches xsimd's API, so version differences (8.1 vs newer) stay here.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_DETAIL_XSIMD_COMPAT_HPP
#define ENVMOTION_DETAIL_XSIMD_COMPAT_HPP

#include <envmotion/config.hpp>
#include <envmotion/detail/gcc12_avx512_guard.hpp>

#include <cstddef>

#if ENVMOTION_HAS_XSIMD
ENVMOTION_GCC12_AVX512_GUARD_BEGIN
#include <xsimd/xsimd.hpp>
ENVMOTION_GCC12_AVX512_GUARD_END
#endif

/// The instruction set this translation unit's SIMD code is compiled for, from the compiler's
/// predefined macros (the flags): the name of the inline namespace that holds every function whose
/// code depends on it (here and in nn/detail/simd/), so translation units compiled with different
/// flags (the run-time dispatched kernels of the compiled parts, src/dispatch/) never share an
/// inline function by name (one definition rule), and the level a kernel runs is visible in its
/// symbol. ENVMOTION_SIMD_ISA_NAME is the same as a string.
#if !ENVMOTION_HAS_XSIMD
#define ENVMOTION_SIMD_ISA scalar
#elif defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512DQ__) && defined(__AVX512VL__)
#define ENVMOTION_SIMD_ISA avx512
#elif defined(__AVX512F__)
#define ENVMOTION_SIMD_ISA avx512f
#elif defined(__AVX2__) && defined(__FMA__)
#define ENVMOTION_SIMD_ISA avx2
#elif defined(__AVX2__)
#define ENVMOTION_SIMD_ISA avx2_nofma
#elif defined(__AVX__)
#define ENVMOTION_SIMD_ISA avx
#elif defined(__SSE4_1__)
#define ENVMOTION_SIMD_ISA sse4_1
#elif defined(__SSE2__) || defined(_M_X64)
#define ENVMOTION_SIMD_ISA sse2
#elif defined(__ARM_NEON) || defined(__ARM_NEON__)
#define ENVMOTION_SIMD_ISA neon
#else
#define ENVMOTION_SIMD_ISA generic
#endif
#define ENVMOTION_SIMD_ISA_STR2(x) #x
#define ENVMOTION_SIMD_ISA_STR(x) ENVMOTION_SIMD_ISA_STR2(x)
#define ENVMOTION_SIMD_ISA_NAME ENVMOTION_SIMD_ISA_STR(ENVMOTION_SIMD_ISA)

namespace envmotion::detail::simd {
inline namespace ENVMOTION_SIMD_ISA {

#if ENVMOTION_HAS_XSIMD
/// Batch of T at the widest architecture the compiler flags enable (xsimd::default_arch):
/// SSE2 (4 floats) without -m flags, AVX-512 (16 floats) with -march=native on AVX-512 machines.
template <class T>
using batch = xsimd::batch<T>;

/// Number of T lanes in batch<T>.
template <class T>
inline constexpr std::size_t width = xsimd::batch<T>::size;

/// Horizontal sum of all lanes. xsimd 8.1 names it hadd; xsimd >= 9 names it reduce_add.
template <class T, class A>
inline T reduce_add(const xsimd::batch<T, A>& b) noexcept {
#if XSIMD_VERSION_MAJOR >= 9
    return xsimd::reduce_add(b);
#else
    return xsimd::hadd(b);
#endif
}

/// Fused multiply-add a * b + c (xsimd emulates it where the target lacks FMA).
template <class T, class A>
inline xsimd::batch<T, A> fma(const xsimd::batch<T, A>& a, const xsimd::batch<T, A>& b,
                              const xsimd::batch<T, A>& c) noexcept {
    return xsimd::fma(a, b, c);
}

template <class T>
inline batch<T> load_aligned(const T* p) noexcept { return batch<T>::load_aligned(p); }
template <class T>
inline batch<T> load_unaligned(const T* p) noexcept { return batch<T>::load_unaligned(p); }
template <class T>
inline batch<T> broadcast(T v) noexcept { return batch<T>(v); }
#else
/// Without xsimd the SIMD code paths run on "batches" of one lane.
template <class T>
inline constexpr std::size_t width = 1;
#endif

/// Round n up to a multiple of the float batch width (the padding used for SIMD-friendly rows).
inline constexpr std::size_t pad_to_width(std::size_t n, std::size_t w) noexcept {
    return (n + w - 1) / w * w;
}

}  // namespace ENVMOTION_SIMD_ISA
}  // namespace envmotion::detail::simd

// ---- Additions for the nn kernels (reduced-precision weight loads, maths, stores). ----
#include <cstdint>
#include <cstring>
#if ENVMOTION_HAS_XSIMD && (defined(__SSE4_1__) || defined(__AVX2__) || defined(__AVX512F__))
ENVMOTION_GCC12_AVX512_GUARD_BEGIN
#include <immintrin.h>
ENVMOTION_GCC12_AVX512_GUARD_END
#endif

namespace envmotion::detail::simd {
inline namespace ENVMOTION_SIMD_ISA {

#if ENVMOTION_HAS_XSIMD
template <class T>
inline void store_aligned(T* p, const batch<T>& b) noexcept { b.store_aligned(p); }
template <class T>
inline void store_unaligned(T* p, const batch<T>& b) noexcept { b.store_unaligned(p); }
template <class T>
inline batch<T> exp(const batch<T>& b) noexcept { return xsimd::exp(b); }
template <class T>
inline batch<T> tanh(const batch<T>& b) noexcept { return xsimd::tanh(b); }
template <class T>
inline batch<T> max(const batch<T>& a, const batch<T>& b) noexcept { return xsimd::max(a, b); }

/// width<float> signed 8-bit integers at p (any alignment) widened to float lanes
/// (native sign-extend + convert on SSE4.1 / AVX2 / AVX-512F, a scalar gather elsewhere).
/// (F is always float; a template so only the branch of the active width is instantiated.)
template <class F = float>
inline batch<F> load_i8_as_f32(const std::int8_t* p) noexcept {
#if defined(__AVX512F__)
    if constexpr (width<F> == 16) {
        const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
        return batch<F>(_mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(v)));
    } else
#endif
#if defined(__AVX2__)
    if constexpr (width<F> == 8) {
        const __m128i v = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p));
        return batch<F>(_mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(v)));
    } else
#endif
#if defined(__SSE4_1__)
    if constexpr (width<F> == 4) {
        std::int32_t word;
        std::memcpy(&word, p, sizeof word);
        return batch<F>(_mm_cvtepi32_ps(_mm_cvtepi8_epi32(_mm_cvtsi32_si128(word))));
    } else
#endif
    {
        alignas(64) F tmp[width<F>];
        for (std::size_t i = 0; i < width<F>; ++i) tmp[i] = static_cast<F>(p[i]);
        return batch<F>::load_aligned(tmp);
    }
}

/// a * b + c rounded once, on every width. xsimd 8.1 has no AVX-512 fma kernel and emits a * b + c,
/// which the compiler fuses or not depending on context (GCC's Zen tuning avoids FMA chains):
/// results of the same kernel would differ between call sites. This uses the native instruction.
template <class F = float>
inline batch<F> fused_multiply_add(const batch<F>& a, const batch<F>& b, const batch<F>& c) noexcept {
#if defined(__AVX512F__)
    if constexpr (width<F> == 16) {
        return batch<F>(_mm512_fmadd_ps(a, b, c));
    } else
#endif
    {
        return xsimd::fma(a, b, c);
    }
}

/// width<float> 32-bit lanes at p (64-byte aligned), each holding two bfloat16 values (the low
/// half is the first in memory): returns them widened to float by shifting (exact, portable
/// at every width).
inline void load_bf16_pairs(const std::uint32_t* p, batch<float>& first,
                            batch<float>& second) noexcept {
    const auto v = xsimd::batch<std::uint32_t>::load_aligned(p);
    first = xsimd::bitwise_cast<batch<float>>(v << 16);
    second = xsimd::bitwise_cast<batch<float>>(v & xsimd::batch<std::uint32_t>(0xFFFF0000u));
}
#endif

#if ENVMOTION_HAS_XSIMD
// Used by the sensor's cell kernels (sensor/cube_grid.hpp).
/// Lane-wise mask ? a : b.
template <class T, class A>
inline xsimd::batch<T, A> select(const xsimd::batch_bool<T, A>& mask, const xsimd::batch<T, A>& a,
                                 const xsimd::batch<T, A>& b) noexcept {
    return xsimd::select(mask, a, b);
}
/// True when any lane of the mask is set.
template <class T, class A>
inline bool any(const xsimd::batch_bool<T, A>& mask) noexcept { return xsimd::any(mask); }
#endif

}  // namespace ENVMOTION_SIMD_ISA
}  // namespace envmotion::detail::simd

#endif
