// Activation functions for nn::Dense (identity, tanh, sigmoid, relu) as tag types.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_ACTIVATIONS_HPP
#define ENVMOTION_NN_ACTIVATIONS_HPP

#include <envmotion/detail/xsimd_compat.hpp>

#include <cmath>
#include <cstddef>

namespace envmotion::nn {

/// Scalar logistic function 1 / (1 + exp(-x)) (saturates cleanly: exp overflow gives 0).
template <class T>
inline T sigmoid(T x) noexcept {
    return T(1) / (T(1) + std::exp(-x));
}

namespace activation {

/// y = x (the paper's output layer: rotations are regressed directly).
struct Identity {
    static constexpr const char* name = "identity";
    template <class T>
    static T apply(T x) noexcept { return x; }
#if ENVMOTION_HAS_XSIMD
    template <class T>
    static envmotion::detail::simd::batch<T> apply(const envmotion::detail::simd::batch<T>& x) noexcept {
        return x;
    }
#endif
};

/// y = tanh(x).
struct Tanh {
    static constexpr const char* name = "tanh";
    template <class T>
    static T apply(T x) noexcept { return std::tanh(x); }
#if ENVMOTION_HAS_XSIMD
    template <class T>
    static envmotion::detail::simd::batch<T> apply(const envmotion::detail::simd::batch<T>& x) noexcept {
        return envmotion::detail::simd::tanh(x);
    }
#endif
};

/// y = 1 / (1 + exp(-x)).
struct Sigmoid {
    static constexpr const char* name = "sigmoid";
    template <class T>
    static T apply(T x) noexcept { return sigmoid(x); }
#if ENVMOTION_HAS_XSIMD
    template <class T>
    static envmotion::detail::simd::batch<T> apply(const envmotion::detail::simd::batch<T>& x) noexcept {
        using B = envmotion::detail::simd::batch<T>;
        return B(T(1)) / (B(T(1)) + envmotion::detail::simd::exp(-x));
    }
#endif
};

/// y = max(x, 0).
struct Relu {
    static constexpr const char* name = "relu";
    template <class T>
    static T apply(T x) noexcept { return x > T(0) ? x : T(0); }
#if ENVMOTION_HAS_XSIMD
    template <class T>
    static envmotion::detail::simd::batch<T> apply(const envmotion::detail::simd::batch<T>& x) noexcept {
        return envmotion::detail::simd::max(x, envmotion::detail::simd::batch<T>(T(0)));
    }
#endif
};

}  // namespace activation
}  // namespace envmotion::nn

#endif
