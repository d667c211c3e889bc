// Weight matrices as the backends read them: row-major (Reference) or SIMD panels (Simd).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DETAIL_PACKED_MATRIX_HPP
#define ENVMOTION_NN_DETAIL_PACKED_MATRIX_HPP

#include <envmotion/detail/xsimd_compat.hpp>
#include <envmotion/nn/detail/aligned_buffer.hpp>
#include <envmotion/nn/detail/kernel_table.hpp>
#include <envmotion/nn/weight_storage.hpp>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace envmotion::nn::detail {

/// The float width of this translation unit's Simd kernels (its compiler flags) and its panel height.
inline constexpr std::size_t lanes = envmotion::detail::simd::width<float>;
inline constexpr std::size_t panel_rows = panel_vectors * lanes;

/// n rounded up to a multiple of the SIMD width (w lanes; this translation unit's by default).
inline constexpr std::size_t pad_rows(std::size_t n, std::size_t w = lanes) noexcept {
    return envmotion::detail::simd::pad_to_width(n, w);
}

/// A rows x cols matrix in one of two layouts, 64-byte aligned on the heap.
///
/// The panel width (lanes) is a run-time value, the compile-time width of this translation unit
/// by default: the run-time dispatched kernels (nn/dispatch.hpp) pack for the width of the
/// instruction set chosen at start-up.
///
/// row_major: element (r, c) at r * cols + c (exactly PyTorch's layout).
///
/// panels: rows are padded with zero rows to a multiple of the SIMD width and cut into panels of
/// panel_rows rows (the last panel may hold fewer batches). Inside a panel of R rows, column c
/// is R consecutive values (one per row, so a SIMD load gives one column of R/width rows):
/// element (r, c) sits at panel_base + c * R + (r - first row). bf16 panels store column pairs:
/// the uint32 at panel_base + (c / 2) * R + lane holds columns c & ~1 (low half) and c | 1 (high).
/// A mat-vec is then broadcast(x[c]) * column + acc for every column: no horizontal sums, one
/// sequential stream over the weights, and the same pass serves any number of avatars.
///
/// int8: w(r, c) = q(r, c) * scale(r), scale(r) = max_c |w(r, c)| / 127.
template <WeightType W, Layout L>
class PackedMatrix {
public:
    using element_type = stored_element_t<W, L>;
    static constexpr bool has_scales = std::is_same_v<W, std::int8_t>;

    PackedMatrix() = default;

    /// Packs the row-major fp32 matrix src (rows x cols).
    PackedMatrix(const float* src, std::size_t rows, std::size_t cols, std::size_t panel_lanes = detail::lanes)
        : rows_(rows),
          cols_(cols),
          rows_padded_(L == Layout::panels ? pad_rows(rows, panel_lanes) : rows),
          lanes_(panel_lanes) {
        if constexpr (has_scales) {
            scales_ = AlignedBuffer<float>(rows_padded_);
            for (std::size_t r = 0; r < rows_padded_; ++r)
                scales_[r] = r < rows ? int8_row_scale(src + r * cols, cols) : 1.0f;
        }
        data_ = AlignedBuffer<element_type>(rows_padded_ * col_units());
        for (std::size_t r = 0; r < rows; ++r)
            for (std::size_t c = 0; c < cols; ++c) set(r, c, src[r * cols + c]);
    }

    std::size_t rows() const noexcept { return rows_; }
    std::size_t cols() const noexcept { return cols_; }
    std::size_t rows_padded() const noexcept { return rows_padded_; }
    /// Stored units per row: cols, or (cols + 1) / 2 bf16 pairs.
    std::size_t col_units() const noexcept {
        if constexpr (std::is_same_v<element_type, std::uint32_t>) return (cols_ + 1) / 2;
        else return cols_;
    }
    std::size_t bytes() const noexcept {
        return data_.size() * sizeof(element_type) + scales_.size() * sizeof(float);
    }
    const element_type* data() const noexcept { return data_.data(); }
    const float* scales() const noexcept { return scales_.data(); }

    /// Floats per SIMD batch the panels are packed for.
    std::size_t lanes() const noexcept { return lanes_; }
    std::size_t panel_count() const noexcept { return (rows_padded_ + prows() - 1) / prows(); }
    /// SIMD batches (1..panel_vectors) in panel p.
    std::size_t panel_batches(std::size_t p) const noexcept {
        return std::min(prows(), rows_padded_ - p * prows()) / lanes_;
    }
    const element_type* panel(std::size_t p) const noexcept { return data_.data() + p * prows() * col_units(); }
    /// The view the kernels take (Layout::panels).
    PanelsRef ref() const noexcept { return PanelsRef{data_.data(), scales_.data(), rows_padded_, cols_, lanes_}; }

    /// The weight value (r, c) as the model uses it (dequantised; 0 in padding rows).
    float at(std::size_t r, std::size_t c) const noexcept {
        const element_type e = data_[index(r, c)];
        if constexpr (std::is_same_v<W, float>) {
            return e;
        } else if constexpr (has_scales) {
            return static_cast<float>(e) * scales_[r];
        } else if constexpr (std::is_same_v<element_type, std::uint32_t>) {
            return to_float(bf16{static_cast<std::uint16_t>((c & 1u) ? (e >> 16) : (e & 0xFFFFu))});
        } else {
            return to_float(bf16{e});
        }
    }

private:
    std::size_t index(std::size_t r, std::size_t c) const noexcept {
        if constexpr (L == Layout::row_major) {
            return r * cols_ + c;
        } else {
            const std::size_t p = r / prows();
            const std::size_t rp = panel_batches(p) * lanes_;
            const std::size_t unit = std::is_same_v<element_type, std::uint32_t> ? c / 2 : c;
            return p * prows() * col_units() + unit * rp + (r - p * prows());
        }
    }
    void set(std::size_t r, std::size_t c, float v) noexcept {
        element_type& e = data_[index(r, c)];
        if constexpr (std::is_same_v<W, float>) {
            e = v;
        } else if constexpr (has_scales) {
            e = quantize_int8(v, scales_[r]);
        } else if constexpr (std::is_same_v<element_type, std::uint32_t>) {
            const std::uint32_t b = to_bf16(v).bits;
            e = (c & 1u) ? ((e & 0x0000FFFFu) | (b << 16)) : ((e & 0xFFFF0000u) | b);
        } else {
            e = to_bf16(v).bits;
        }
    }

    std::size_t prows() const noexcept { return panel_vectors * lanes_; }

    std::size_t rows_ = 0, cols_ = 0, rows_padded_ = 0, lanes_ = detail::lanes;
    AlignedBuffer<element_type> data_;
    AlignedBuffer<float> scales_;
};

}  // namespace envmotion::nn::detail

#endif
