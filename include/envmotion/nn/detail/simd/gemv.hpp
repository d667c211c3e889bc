// Simd backend mat-vec over panel-packed weights for 1..B avatars in one pass over the weights.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DETAIL_SIMD_GEMV_HPP
#define ENVMOTION_NN_DETAIL_SIMD_GEMV_HPP

#include <envmotion/detail/gcc12_avx512_guard.hpp>
#include <envmotion/nn/detail/kernel_table.hpp>
#include <envmotion/nn/detail/simd/vec.hpp>

#include <cstddef>
#include <cstdint>
#include <type_traits>

// (GCC 12's false -W(maybe-)uninitialized in its AVX-512 intrinsics, inlined here: see the guard.)
ENVMOTION_GCC12_AVX512_GUARD_BEGIN

/// Bytes ahead of the current column that a single-avatar mat-vec prefetches in software.
/// 0 (the default) leaves streaming to the hardware prefetcher: on Zen 5, 4096 was measured
/// 10-40 % slower (fp32 / int8), the extra instructions cost more than they hide.
#ifndef ENVMOTION_NN_PREFETCH_BYTES
#define ENVMOTION_NN_PREFETCH_BYTES 0
#endif

namespace envmotion::nn::detail::simd {
inline namespace ENVMOTION_SIMD_ISA {

/// Rows of a full panel at this translation unit's width.
inline constexpr std::size_t panel_rows = panel_vectors * lanes;

/// Stored units per row: cols, or (cols + 1) / 2 bf16 pairs (see PackedMatrix).
template <WeightType W>
inline std::size_t col_units(const PanelsRef& m) noexcept {
    return std::is_same_v<W, bf16> ? (m.cols + 1) / 2 : m.cols;
}
inline std::size_t panel_count(const PanelsRef& m) noexcept { return (m.rows_padded + panel_rows - 1) / panel_rows; }
/// SIMD batches (1..panel_vectors) in panel p.
inline std::size_t panel_batches(const PanelsRef& m, std::size_t p) noexcept {
    const std::size_t left = m.rows_padded - p * panel_rows;
    return (left < panel_rows ? left : panel_rows) / lanes;
}
template <WeightType W>
inline const stored_element_t<W, Layout::panels>* panel(const PanelsRef& m, std::size_t p) noexcept {
    return static_cast<const stored_element_t<W, Layout::panels>*>(m.data) + p * panel_rows * col_units<W>(m);
}

/// Avatars per register tile (NB) and SIMD batches of a panel per tile: 2 x NB x batches
/// accumulators must fit the register file (32 vector registers with AVX-512; 16 with SSE / AVX2,
/// where a tile is one avatar). Measured on Zen 5 (batch 32, fp32): 3 avatars x whole panel
/// 2.35 ms, 2 x whole 2.5 ms, 6 x half 3.8 ms, 4 x half 3.7 ms (half panels defeat the L2
/// streamer: every other pair of cache lines per column).
#ifndef ENVMOTION_NN_BATCH_TILE
#define ENVMOTION_NN_BATCH_TILE 3
#endif
#ifndef ENVMOTION_NN_BATCH_PANEL_BATCHES
#define ENVMOTION_NN_BATCH_PANEL_BATCHES 4
#endif
inline constexpr std::size_t batch_tile = lanes >= 16 ? ENVMOTION_NN_BATCH_TILE : 1;
/// SIMD batches of a panel one batched tile covers (2 = half a panel, 4 = the whole panel).
inline constexpr std::size_t batch_panel_batches = ENVMOTION_NN_BATCH_PANEL_BATCHES;

/// acc[b][v] += sum over columns c of W(panel rows v, c) * x[b][c].
/// Summation order, identical for every tile size and SIMD width (so a batched step equals single
/// steps bit for bit, and the dispatch levels agree up to FMA rounding): f32 / int8: the first
/// half of the columns (rounded up) into one accumulator, the second half into a second, each in
/// column order; bf16 (column pairs): even columns into one, odd columns into the other. The two
/// are added at the end; two sets also keep 2 * V independent FMA chains per avatar.
template <WeightType W, std::size_t V, std::size_t NB>
inline void accumulate_panel(const stored_element_t<W, Layout::panels>* panel, std::size_t rp, std::size_t cols,
                             const float* const* x, vfloat (&acc)[NB][V]) noexcept {
    constexpr std::size_t w = lanes;
    using E = stored_element_t<W, Layout::panels>;
    // One avatar streams the weights from memory: prefetch ahead of the hardware prefetcher.
    // (A batch re-reads each panel from cache, where prefetches would only cost issue slots.)
    constexpr std::size_t prefetch_bytes = ENVMOTION_NN_PREFETCH_BYTES;
    auto prefetch = [rp](const E* at) noexcept {
        if constexpr (NB == 1 && prefetch_bytes > 0) {
            const char* c = reinterpret_cast<const char*>(at) + prefetch_bytes;
            for (std::size_t off = 0; off < V * w * sizeof(E) * (std::is_same_v<W, bf16> ? 1 : 2); off += 64)
                __builtin_prefetch(c + off);
            static_cast<void>(rp);
        } else {
            static_cast<void>(at);
            static_cast<void>(rp);
        }
    };
    vfloat odd[NB][V];
    for (std::size_t b = 0; b < NB; ++b)
        for (std::size_t v = 0; v < V; ++v) odd[b][v] = vzero();
    const std::size_t pairs = cols / 2;
    if constexpr (std::is_same_v<W, bf16>) {
        for (std::size_t jp = 0; jp < pairs; ++jp) {
            const std::uint32_t* wp = panel + jp * rp;
            prefetch(wp);
            for (std::size_t v = 0; v < V; ++v) {
                vfloat lo, hi;
                vload_bf16_pairs(wp + v * w, lo, hi);
                for (std::size_t b = 0; b < NB; ++b) {
                    acc[b][v] = vfma(lo, vbroadcast(x[b][2 * jp]), acc[b][v]);
                    odd[b][v] = vfma(hi, vbroadcast(x[b][2 * jp + 1]), odd[b][v]);
                }
            }
        }
        if (cols & 1u) {  // last (even) column alone: its pair partner is zero padding
            const std::uint32_t* wp = panel + pairs * rp;
            for (std::size_t v = 0; v < V; ++v) {
                vfloat lo, hi;
                vload_bf16_pairs(wp + v * w, lo, hi);
                for (std::size_t b = 0; b < NB; ++b) acc[b][v] = vfma(lo, vbroadcast(x[b][cols - 1]), acc[b][v]);
            }
        }
    } else {
        auto load = [](const stored_element_t<W, Layout::panels>* p) noexcept {
            if constexpr (std::is_same_v<W, float>) return vload(p);
            else return vload_i8(p);
        };
        // Two streams through the panel: columns [0, h) into acc, [h, cols) into odd, each in
        // column order. Two concurrent sequential streams keep more cache-line requests in flight
        // than one (the L2 streamer restarts at every 4 KiB page): measured on a Sapphire Rapids
        // class Xeon, paper fp32 step 730 -> 652 us (median of 8), at Eigen's GEMV speed.
        const std::size_t h = (cols + 1) / 2, rest = cols - h;
        for (std::size_t j = 0; j < rest; ++j) {
            const auto* wa = panel + j * rp;
            const auto* wb = panel + (h + j) * rp;
            prefetch(wa);
            prefetch(wb);
            for (std::size_t v = 0; v < V; ++v) {
                vfloat w0 = load(wa + v * w), w1 = load(wb + v * w);
                if constexpr (NB > 1) {
                    // Each weight vector feeds NB avatars: load it once. Left alone, g++ folds the
                    // load into all NB FMAs (a memory operand each), and a tile of 3 avatars then
                    // issues 30 loads per 24 FMAs: load-bound.
                    vkeep(w0);
                    vkeep(w1);
                }
                for (std::size_t b = 0; b < NB; ++b) {
                    acc[b][v] = vfma(w0, vbroadcast(x[b][j]), acc[b][v]);
                    odd[b][v] = vfma(w1, vbroadcast(x[b][h + j]), odd[b][v]);
                }
            }
        }
        if (h > rest) {
            const auto* wp = panel + (h - 1) * rp;
            for (std::size_t v = 0; v < V; ++v) {
                const vfloat w0 = load(wp + v * w);
                for (std::size_t b = 0; b < NB; ++b) acc[b][v] = vfma(w0, vbroadcast(x[b][h - 1]), acc[b][v]);
            }
        }
    }
    for (std::size_t b = 0; b < NB; ++b)
        for (std::size_t v = 0; v < V; ++v) acc[b][v] = acc[b][v] + odd[b][v];
}

/// One panel for NB avatars: y[b][rows] = (accumulate ? y[b] : bias) + scale * (W x[b]).
/// Batches v0 .. v0 + V - 1 of panel p.
template <WeightType W, std::size_t V, std::size_t NB>
inline void run_panel(const PanelsRef& m, std::size_t p, std::size_t v0,
                      const float* const* x, const float* bias, float* const* y, bool accumulate) noexcept {
    constexpr bool has_scales = std::is_same_v<W, std::int8_t>;
    vfloat acc[NB][V];
    for (std::size_t b = 0; b < NB; ++b)
        for (std::size_t v = 0; v < V; ++v) acc[b][v] = vzero();
    accumulate_panel<W, V, NB>(panel<W>(m, p) + v0 * lanes, panel_batches(m, p) * lanes, m.cols, x, acc);
    const std::size_t row0 = p * panel_rows + v0 * lanes;
    for (std::size_t v = 0; v < V; ++v) {
        const std::size_t r = row0 + v * lanes;
        vfloat scale = vbroadcast(1.0f);
        if constexpr (has_scales) scale = vload(m.scales + r);
        const vfloat base = accumulate ? vzero() : (bias ? vload(bias + r) : vzero());
        for (std::size_t b = 0; b < NB; ++b) {
            const vfloat add = accumulate ? vload(y[b] + r) : base;
            vstore(y[b] + r, has_scales ? vfma(acc[b][v], scale, add) : acc[b][v] + add);
        }
    }
}

template <WeightType W, std::size_t NB>
inline void run_panel_any(const PanelsRef& m, std::size_t p, const float* const* x,
                          const float* bias, float* const* y, bool accumulate) noexcept {
    const std::size_t vp = panel_batches(m, p);
    if constexpr (NB == 1) {
        switch (vp) {
            case 4: run_panel<W, 4, 1>(m, p, 0, x, bias, y, accumulate); break;
            case 3: run_panel<W, 3, 1>(m, p, 0, x, bias, y, accumulate); break;
            case 2: run_panel<W, 2, 1>(m, p, 0, x, bias, y, accumulate); break;
            default: run_panel<W, 1, 1>(m, p, 0, x, bias, y, accumulate); break;
        }
    } else {
        if constexpr (batch_panel_batches >= 4) {
            switch (vp) {
                case 4: run_panel<W, 4, NB>(m, p, 0, x, bias, y, accumulate); break;
                case 3: run_panel<W, 3, NB>(m, p, 0, x, bias, y, accumulate); break;
                case 2: run_panel<W, 2, NB>(m, p, 0, x, bias, y, accumulate); break;
                default: run_panel<W, 1, NB>(m, p, 0, x, bias, y, accumulate); break;
            }
        } else {
            for (std::size_t v0 = 0; v0 < vp; v0 += 2) {
                if (vp - v0 >= 2) run_panel<W, 2, NB>(m, p, v0, x, bias, y, accumulate);
                else run_panel<W, 1, NB>(m, p, v0, x, bias, y, accumulate);
            }
        }
    }
}

template <WeightType W, std::size_t NB = batch_tile>
inline void run_tile(const PanelsRef& m, std::size_t p, std::size_t nb,
                     const float* const* x, const float* bias, float* const* y, bool accumulate) noexcept {
    if constexpr (NB == 1) {
        run_panel_any<W, 1>(m, p, x, bias, y, accumulate);
    } else {
        if (nb == NB) run_panel_any<W, NB>(m, p, x, bias, y, accumulate);
        else run_tile<W, NB - 1>(m, p, nb, x, bias, y, accumulate);
    }
}

/// For avatars b in [0, n): y(b)[0, rows_padded) = (accumulate ? y(b) : bias) + W * x(b).
/// x(b) must hold m.cols floats (any alignment); y(b) rows_padded floats, 64-byte aligned.
/// Loops panels outermost, so each panel is read from memory once for all n avatars. m must be
/// packed for this translation unit's width (m.lanes == lanes).
template <WeightType W, class GetX, class GetY>
inline void gemv(const PanelsRef& m, std::size_t n, GetX&& get_x, GetY&& get_y, const float* bias,
                 bool accumulate) noexcept {
    static_assert(panel_vectors == 4, "run_panel_any dispatches 1..4 batches per panel");
    ENVMOTION_ASSERT(m.lanes == lanes, "gemv: matrix packed for another SIMD width");
    const std::size_t panels = panel_count(m);
    for (std::size_t p = 0; p < panels; ++p) {
        for (std::size_t b0 = 0; b0 < n; b0 += batch_tile) {
            const std::size_t nb = n - b0 < batch_tile ? n - b0 : batch_tile;
            const float* xs[batch_tile];
            float* ys[batch_tile];
            for (std::size_t b = 0; b < nb; ++b) {
                xs[b] = get_x(b0 + b);
                ys[b] = get_y(b0 + b);
            }
            run_tile<W>(m, p, nb, xs, bias, ys, accumulate);
        }
    }
}

/// LSTM cell update of hidden units [k0, k1) (multiples of the width) over gates laid out
/// [i | f | g | o], each block `stride` floats (padded): c = sigma(f) * c + sigma(i) * tanh(g) in
/// place, h = sigma(o) * tanh(c) into h. Padding lanes stay 0.
inline void lstm_cell_range(const float* gates, std::size_t stride, std::size_t k0, std::size_t k1, float* c, float* h) noexcept {
    for (std::size_t k = k0; k < k1; k += lanes) {
        const vfloat i = vsigmoid(vload(gates + k));
        const vfloat f = vsigmoid(vload(gates + stride + k));
        const vfloat g = vtanh(vload(gates + 2 * stride + k));
        const vfloat o = vsigmoid(vload(gates + 3 * stride + k));
        const vfloat cn = vfma(f, vload(c + k), i * g);
        vstore(c + k, cn);
        vstore(h + k, o * vtanh(cn));
    }
}

/// The LSTM cell update of every hidden unit (lstm_cell_range over [0, stride)).
inline void lstm_cell(const float* gates, std::size_t stride, float* c, float* h) noexcept { lstm_cell_range(gates, stride, 0, stride, c, h); }

/// y[0, n) = Act(y) in place, n a multiple of the width (padding included).
template <class Act>
inline void apply_activation(float* y, std::size_t n) noexcept {
    for (std::size_t k = 0; k < n; k += lanes) {
#if ENVMOTION_HAS_XSIMD
        vstore(y + k, Act::apply(vload(y + k)));
#else
        y[k] = Act::apply(y[k]);
#endif
    }
}

}  // namespace ENVMOTION_SIMD_ISA
}  // namespace envmotion::nn::detail::simd

ENVMOTION_GCC12_AVX512_GUARD_END

#endif
