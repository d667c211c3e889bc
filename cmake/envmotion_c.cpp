// The one compiled part of envmotion: the C ABI (include/envmotion/c_api.h) as the shared library
// envmotion_c, for game engines and other languages (C#/Unity via P/Invoke). docs/c_api.md.
// SPDX-License-Identifier: MIT
#include <envmotion/c_api_impl.hpp>
