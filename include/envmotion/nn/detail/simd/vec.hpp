// The float vector type the Simd kernels use: xsimd's batch, or a one-lane stand-in without xsimd.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DETAIL_SIMD_VEC_HPP
#define ENVMOTION_NN_DETAIL_SIMD_VEC_HPP

#include <envmotion/detail/xsimd_compat.hpp>
#include <envmotion/nn/weight_storage.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>

namespace envmotion::nn::detail::simd {
/// Everything here depends on the instruction set the flags select (see detail/xsimd_compat.hpp).
inline namespace ENVMOTION_SIMD_ISA {

namespace cs = envmotion::detail::simd;

/// Floats per vfloat in this translation unit.
inline constexpr std::size_t lanes = cs::width<float>;

#if ENVMOTION_HAS_XSIMD
using vfloat = cs::batch<float>;
inline vfloat vzero() noexcept { return vfloat(0.0f); }
inline vfloat vbroadcast(float v) noexcept { return vfloat(v); }
inline vfloat vload(const float* p) noexcept { return cs::load_aligned(p); }
inline void vstore(float* p, const vfloat& v) noexcept { cs::store_aligned(p, v); }
inline vfloat vfma(const vfloat& a, const vfloat& b, const vfloat& c) noexcept {
    return cs::fused_multiply_add(a, b, c);
}
inline vfloat vexp(const vfloat& a) noexcept { return cs::exp(a); }
inline vfloat vtanh(const vfloat& a) noexcept { return cs::tanh(a); }
inline vfloat vload_i8(const std::int8_t* p) noexcept { return cs::load_i8_as_f32(p); }
inline void vload_bf16_pairs(const std::uint32_t* p, vfloat& lo, vfloat& hi) noexcept {
    cs::load_bf16_pairs(p, lo, hi);
}
/// Makes v opaque to the optimiser, so that it stays in a register: the load that produced it can
/// no longer be folded into every instruction that uses it as a memory operand (one load per use).
/// No code of its own; a no-op off x86.
inline void vkeep(vfloat& v) noexcept {
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
    typename vfloat::register_type r = v;
    __asm__(""
            : "+v"(r));
    v = vfloat(r);
#else
    static_cast<void>(v);
#endif
}
#else
/// One float lane with the operators the kernels use (ENVMOTION_HAS_XSIMD=0).
struct vfloat {
    float v;
    friend vfloat operator+(vfloat a, vfloat b) noexcept { return {a.v + b.v}; }
    friend vfloat operator-(vfloat a, vfloat b) noexcept { return {a.v - b.v}; }
    friend vfloat operator*(vfloat a, vfloat b) noexcept { return {a.v * b.v}; }
    friend vfloat operator/(vfloat a, vfloat b) noexcept { return {a.v / b.v}; }
    friend vfloat operator-(vfloat a) noexcept { return {-a.v}; }
};
inline vfloat vzero() noexcept { return {0.0f}; }
inline vfloat vbroadcast(float v) noexcept { return {v}; }
inline vfloat vload(const float* p) noexcept { return {*p}; }
inline void vstore(float* p, const vfloat& v) noexcept { *p = v.v; }
inline vfloat vfma(const vfloat& a, const vfloat& b, const vfloat& c) noexcept {
    return {std::fma(a.v, b.v, c.v)};
}
inline vfloat vexp(const vfloat& a) noexcept { return {std::exp(a.v)}; }
inline vfloat vtanh(const vfloat& a) noexcept { return {std::tanh(a.v)}; }
inline vfloat vload_i8(const std::int8_t* p) noexcept { return {static_cast<float>(*p)}; }
inline void vload_bf16_pairs(const std::uint32_t* p, vfloat& lo, vfloat& hi) noexcept {
    lo.v = to_float(bf16{static_cast<std::uint16_t>(*p & 0xFFFFu)});
    hi.v = to_float(bf16{static_cast<std::uint16_t>(*p >> 16)});
}
inline void vkeep(vfloat&) noexcept {}
#endif

inline vfloat vsigmoid(const vfloat& a) noexcept {
    const vfloat one = vbroadcast(1.0f);
    return one / (one + vexp(-a));
}

}  // namespace ENVMOTION_SIMD_ISA
}  // namespace envmotion::nn::detail::simd

#endif
