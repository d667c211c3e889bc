// nn::dispatch: the Simd kernels chosen at start-up from CPUID (compiled parts; link envmotion::dispatch).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_NN_DISPATCH_HPP
#define ENVMOTION_NN_DISPATCH_HPP

#include <envmotion/nn/detail/kernel_table.hpp>

#include <string>
#include <string_view>
#include <vector>

/// Run-time dispatch for the compiled parts (the CLI, envmotion_c, the benchmarks): the network
/// kernels are compiled once per instruction set in their own small translation units
/// (src/dispatch/kernels_<isa>.cpp; on x86-64: sse2 = the x86-64 baseline, avx2 = x86-64-v3
/// (AVX2 + FMA), avx512 = x86-64-v4 (AVX-512 F/BW/DQ/VL); elsewhere one level for the target's
/// flags), and one is chosen on first use: the best the CPU and the OS (XSAVE state) support, or
/// the one the environment variable ENVMOTION_SIMD names (sse2|avx2|avx512|...). These
/// functions are defined in the static library envmotion::dispatch, not in the headers;
/// header-only code selects its kernels with its compiler flags (detail::simd::kernel_table()).
namespace envmotion::nn::dispatch {

/// Every level compiled into this build, baseline first (whether or not this CPU runs it).
std::vector<const detail::KernelTable*> compiled();
/// The compiled levels this CPU and OS support, baseline first (the last is the best).
std::vector<const detail::KernelTable*> available();
/// The level named `isa` if it is compiled in and this CPU supports it, else nullptr.
const detail::KernelTable* find(std::string_view isa) noexcept;
/// The level used by make_network in the compiled parts, chosen once (thread-safe): ENVMOTION_SIMD
/// if set and non-empty, else the best available. invalid_argument naming the variable, the
/// value and the available levels when ENVMOTION_SIMD names an unknown level or one this CPU lacks.
const detail::KernelTable& active();
/// One line for `envmotion nn info` and logs: "avx512 (available: sse2 avx2 avx512; ENVMOTION_SIMD unset)".
std::string describe();

}  // namespace envmotion::nn::dispatch

#endif
