// detail::simd::kernel_table(): this translation unit's Simd kernels (its flags' instruction set) as a KernelTable.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DETAIL_SIMD_KERNEL_TABLE_IMPL_HPP
#define ENVMOTION_NN_DETAIL_SIMD_KERNEL_TABLE_IMPL_HPP

#include <envmotion/detail/gcc12_avx512_guard.hpp>
#include <envmotion/nn/detail/kernel_table.hpp>
#include <envmotion/nn/detail/simd/gemv.hpp>
#include <envmotion/nn/detail/simd/vec.hpp>

#include <cstddef>
#include <cstdint>

ENVMOTION_GCC12_AVX512_GUARD_BEGIN

namespace envmotion::nn::detail::simd {
inline namespace ENVMOTION_SIMD_ISA {

template <WeightType W>
inline void gemv_arrays(const PanelsRef& m, std::size_t n, const float* const* x, const float* bias, float* const* y,
                        bool accumulate) noexcept {
    gemv<W>(
        m, n, [x](std::size_t b) { return x[b]; }, [y](std::size_t b) { return y[b]; }, bias, accumulate);
}

inline float fma_loop(std::size_t iterations) noexcept {
    // 16 independent chains hide the FMA latency (4 cycles x 2 ports on current x86 cores);
    // the multiplier is just below 1 and the addend small, so values stay finite and normal.
    constexpr std::size_t chains = 16;
    vfloat acc[chains];
    for (std::size_t k = 0; k < chains; ++k) acc[k] = vbroadcast(1.0f + 0.001f * static_cast<float>(k));
    const vfloat a = vbroadcast(0.999999f), b = vbroadcast(1e-7f);
    for (std::size_t i = 0; i < iterations; ++i)
        for (std::size_t k = 0; k < chains; ++k) acc[k] = vfma(acc[k], a, b);
    vfloat s = vzero();
    for (std::size_t k = 0; k < chains; ++k) s = s + acc[k];
    alignas(64) float out[lanes];
    vstore(out, s);
    float r = 0.0f;
    for (std::size_t k = 0; k < lanes; ++k) r += out[k];
    return r;
}

inline float read_sum(const float* p, std::size_t n) noexcept {
    // Four quarters of the buffer read concurrently, two accumulators each: several sequential
    // streams keep more cache-line requests in flight than one (measured 28 GB/s against 25 GB/s
    // for one stream on a Sapphire Rapids class Xeon), so this is the machine's streaming read
    // bandwidth, not one loop's.
    constexpr std::size_t streams = 4, chains = 2;
    vfloat acc[streams][chains];
    for (auto& a : acc)
        for (auto& c : a) c = vzero();
    const std::size_t part = n / streams;
    for (std::size_t i = 0; i + chains * lanes <= part; i += chains * lanes)
        for (std::size_t s = 0; s < streams; ++s)
            for (std::size_t k = 0; k < chains; ++k) acc[s][k] = acc[s][k] + vload(p + s * part + i + k * lanes);
    vfloat sum = vzero();
    for (auto& a : acc)
        for (auto& c : a) sum = sum + c;
    alignas(64) float out[lanes];
    vstore(out, sum);
    float r = 0.0f;
    for (std::size_t k = 0; k < lanes; ++k) r += out[k];
    return r;
}

/// The kernels compiled in this translation unit (ENVMOTION_SIMD_ISA_NAME, `lanes` floats wide).
inline const KernelTable& kernel_table() noexcept {
    static const KernelTable table{ENVMOTION_SIMD_ISA_NAME, lanes, &gemv_arrays<float>, &gemv_arrays<bf16>,
                                   &gemv_arrays<std::int8_t>, &lstm_cell, &fma_loop, &read_sum};
    return table;
}

}  // namespace ENVMOTION_SIMD_ISA
}  // namespace envmotion::nn::detail::simd

ENVMOTION_GCC12_AVX512_GUARD_END

#endif
