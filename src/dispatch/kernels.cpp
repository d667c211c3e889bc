// One instruction set's Simd kernels: compiled once per dispatch level with that level's flags
// (cmake/envmotion_dispatch.cmake sets -march and ENVMOTION_DISPATCH_LEVEL for each object library).
// SPDX-License-Identifier: MIT
//
// Only the kernel headers belong here (xsimd, nn/detail/simd/): every inline function they define
// lives in the inline namespace named after the instruction set (detail/xsimd_compat.hpp), so no
// function compiled with these flags can stand in for another translation unit's copy at link time.
// ctest dispatch_symbols checks that with nm.
#include <envmotion/nn/detail/simd/kernel_table_impl.hpp>

#include <string_view>

#ifndef ENVMOTION_DISPATCH_LEVEL
#error "ENVMOTION_DISPATCH_LEVEL (sse2, avx2, avx512, native) is set by cmake/envmotion_dispatch.cmake"
#endif
#define ENVMOTION_DISPATCH_STR2(x) #x
#define ENVMOTION_DISPATCH_STR(x) ENVMOTION_DISPATCH_STR2(x)

// The flags must give the instruction set the level is named after (native: whatever they give).
static_assert(std::string_view(ENVMOTION_DISPATCH_STR(ENVMOTION_DISPATCH_LEVEL)) == "native" ||
                  std::string_view(ENVMOTION_DISPATCH_STR(ENVMOTION_DISPATCH_LEVEL)) == ENVMOTION_SIMD_ISA_NAME,
              "this dispatch level's compiler flags select another instruction set");

namespace envmotion::nn::dispatch::levels {
const detail::KernelTable& ENVMOTION_DISPATCH_LEVEL() noexcept { return detail::simd::kernel_table(); }
}  // namespace envmotion::nn::dispatch::levels
