// Backend tags for the nn layers: Reference (plain loops, the oracle) and Simd (xsimd kernels).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_BACKEND_HPP
#define ENVMOTION_NN_BACKEND_HPP

#include <envmotion/detail/xsimd_compat.hpp>

#include <cstddef>
#include <type_traits>

namespace envmotion::nn {

/// Backends are empty tag types chosen per layer as a template argument, so both can live in
/// one binary and be compared side by side (tests, benchmarks).
namespace backend {

/// Plain scalar loops over row-major PyTorch-layout weights, accumulation in the order a
/// textbook writes it. Slow; the oracle the Simd backend is tested against.
struct Reference {
    static constexpr const char* name = "reference";
};

/// Packed "panel" weights and xsimd kernels at the width the compiler flags enable
/// (4 floats without -m flags, 16 with -march=native on AVX-512). With ENVMOTION_HAS_XSIMD=0 the
/// same kernels run on one-lane "batches".
struct Simd {
    static constexpr const char* name = "simd";
};

}  // namespace backend

/// True for the two backend tags.
template <class B>
concept Backend = std::is_same_v<B, backend::Reference> || std::is_same_v<B, backend::Simd>;

/// Number of float lanes the Simd backend uses in this translation unit.
inline constexpr std::size_t simd_width = envmotion::detail::simd::width<float>;

}  // namespace envmotion::nn

#endif
