// The Simd kernels of one instruction set as a table of plain functions over raw panel views.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DETAIL_KERNEL_TABLE_HPP
#define ENVMOTION_NN_DETAIL_KERNEL_TABLE_HPP

#include <envmotion/nn/weight_storage.hpp>

#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace envmotion::nn::detail {

enum class Layout { row_major,
                    panels };

/// SIMD batches per full panel (a panel is panel_vectors x lanes rows).
inline constexpr std::size_t panel_vectors = 4;

/// What one stored element is: float; int8; bf16 as uint16 (row-major) or as a uint32 holding
/// the bf16 of two adjacent columns (panels, low half = even column).
template <WeightType W, Layout L>
using stored_element_t =
    std::conditional_t<std::is_same_v<W, bf16>,
                       std::conditional_t<L == Layout::panels, std::uint32_t, std::uint16_t>, W>;

/// A panel-packed matrix as the kernels read it (see PackedMatrix for the layout): no methods, so
/// it can cross between translation units compiled for different instruction sets.
struct PanelsRef {
    const void* data = nullptr;     ///< stored elements (float, int8 or bf16 pairs), 64-byte aligned
    const float* scales = nullptr;  ///< int8 only: one scale per padded row
    std::size_t rows_padded = 0;    ///< rows rounded up to a multiple of lanes
    std::size_t cols = 0;
    std::size_t lanes = 0;  ///< the float width the matrix was packed for
};

/// y(b) = (accumulate ? y(b) : bias) + W x(b) for b in [0, n): x[b] holds cols floats (any
/// alignment), y[b] rows_padded floats (64-byte aligned), bias rows_padded floats or null.
using GemvFn = void (*)(const PanelsRef& m, std::size_t n, const float* const* x, const float* bias,
                        float* const* y, bool accumulate) noexcept;

/// The kernels of one instruction set (nn/detail/simd/kernel_table_impl.hpp fills it). Header-only
/// code uses the one its compiler flags select (detail::simd::kernel_table()); the compiled parts
/// choose one at start-up from CPUID (nn/dispatch.hpp).
struct KernelTable {
    const char* isa = "";   ///< "sse2", "avx2", "avx512", "neon", "scalar", ...
    std::size_t lanes = 1;  ///< floats per SIMD register (the panel width matrices are packed for)
    GemvFn gemv_f32 = nullptr;
    GemvFn gemv_bf16 = nullptr;
    GemvFn gemv_i8 = nullptr;
    /// LSTM cell over gates [i | f | g | o], each `stride` floats: c, h updated in place.
    void (*lstm_cell)(const float* gates, std::size_t stride, float* c, float* h) noexcept = nullptr;
    /// Benchmarks: `iterations` rounds of 16 independent FMA chains at full width; returns a sum so
    /// the work is kept (2 * 16 * lanes * iterations floating-point operations).
    float (*fma_loop)(std::size_t iterations) noexcept = nullptr;
    /// Benchmarks: the sum of n floats (64-byte aligned, n a multiple of 8 * lanes), read as four
    /// concurrent sequential streams (the machine's streaming read bandwidth).
    float (*read_sum)(const float* p, std::size_t n) noexcept = nullptr;

    template <WeightType W>
    GemvFn gemv() const noexcept {
        if constexpr (std::is_same_v<W, float>) return gemv_f32;
        else if constexpr (std::is_same_v<W, bf16>) return gemv_bf16;
        else return gemv_i8;
    }
};

}  // namespace envmotion::nn::detail

#endif
