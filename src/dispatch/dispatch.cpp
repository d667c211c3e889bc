// nn::dispatch: which of the compiled kernel levels this CPU runs, and the one chosen at start-up.
// SPDX-License-Identifier: MIT
#include <envmotion/error.hpp>
#include <envmotion/nn/dispatch.hpp>

#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#if defined(__x86_64__) || defined(_M_X64)
#include <cpuid.h>
#endif

namespace envmotion::nn::dispatch {

namespace levels {
#if ENVMOTION_DISPATCH_X86
const detail::KernelTable& sse2() noexcept;
const detail::KernelTable& avx2() noexcept;
const detail::KernelTable& avx512() noexcept;
#else
const detail::KernelTable& native() noexcept;
#endif
}  // namespace levels

namespace {

#if ENVMOTION_DISPATCH_X86
struct CpuFeatures {
    bool v3 = false;  ///< x86-64-v3: AVX, AVX2, FMA, BMI1/2, F16C, LZCNT, MOVBE + v2, with YMM state enabled
    bool v4 = false;  ///< x86-64-v4: v3 + AVX-512 F/BW/CD/DQ/VL, with ZMM and opmask state enabled
};

unsigned long long xcr0() noexcept {
    unsigned lo = 0, hi = 0;
    __asm__ volatile("xgetbv"
                     : "=a"(lo), "=d"(hi)
                     : "c"(0));
    return (static_cast<unsigned long long>(hi) << 32) | lo;
}

CpuFeatures detect() noexcept {
    CpuFeatures f;
    unsigned a = 0, b = 0, c = 0, d = 0;
    if (!__get_cpuid(1, &a, &b, &c, &d)) return f;
    const unsigned c1 = c;
    auto bit = [](unsigned r, int i) { return ((r >> i) & 1u) != 0; };
    const bool v2 = bit(c1, 0) && bit(c1, 9) && bit(c1, 13) && bit(c1, 19) && bit(c1, 20) && bit(c1, 23);  // sse3 ssse3 cx16 sse4.1 sse4.2 popcnt
    const bool osxsave = bit(c1, 27), avx = bit(c1, 28), fma = bit(c1, 12), movbe = bit(c1, 22), f16c = bit(c1, 29);
    if (!osxsave || !avx) return f;
    const unsigned long long x = xcr0();
    const bool ymm = (x & 0x6u) == 0x6u;    // SSE + AVX state
    const bool zmm = (x & 0xE6u) == 0xE6u;  // + opmask, ZMM_Hi256, Hi16_ZMM
    if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return f;
    const unsigned b7 = b;
    unsigned a8 = 0, b8 = 0, c8 = 0, d8 = 0;
    const bool lzcnt = __get_cpuid(0x80000001u, &a8, &b8, &c8, &d8) && bit(c8, 5);
    f.v3 = v2 && ymm && fma && movbe && f16c && lzcnt && bit(b7, 3) && bit(b7, 5) && bit(b7, 8);    // bmi1 avx2 bmi2
    f.v4 = f.v3 && zmm && bit(b7, 16) && bit(b7, 17) && bit(b7, 28) && bit(b7, 30) && bit(b7, 31);  // f dq cd bw vl
    return f;
}
#endif

struct Registry {
    std::vector<const detail::KernelTable*> compiled, available;
};

const Registry& registry() {
    static const Registry r = [] {
        Registry g;
#if ENVMOTION_DISPATCH_X86
        const CpuFeatures f = detect();
        g.compiled = {&levels::sse2(), &levels::avx2(), &levels::avx512()};
        g.available.push_back(&levels::sse2());
        if (f.v3) g.available.push_back(&levels::avx2());
        if (f.v4) g.available.push_back(&levels::avx512());
#else
        g.compiled = {&levels::native()};
        g.available = g.compiled;
#endif
        return g;
    }();
    return r;
}

std::string names(const std::vector<const detail::KernelTable*>& v) {
    std::string s;
    for (const auto* k : v) s += (s.empty() ? "" : " ") + std::string(k->isa);
    return s;
}

const char* override_value() noexcept {
    const char* e = std::getenv("ENVMOTION_SIMD");
    return e && *e ? e : nullptr;
}

}  // namespace

std::vector<const detail::KernelTable*> compiled() { return registry().compiled; }
std::vector<const detail::KernelTable*> available() { return registry().available; }

const detail::KernelTable* find(std::string_view isa) noexcept {
    for (const auto* k : registry().available)
        if (isa == k->isa) return k;
    return nullptr;
}

const detail::KernelTable& active() {
    static const detail::KernelTable* chosen = [] {
        const auto& r = registry();
        const char* e = override_value();
        if (!e) return r.available.back();
        return find(e);  // nullptr: reported below, on every call
    }();
    if (!chosen) {
        const auto& r = registry();
        const std::string e = override_value() ? override_value() : "";
        bool known = false;
        for (const auto* k : r.compiled) known = known || e == k->isa;
        ENVMOTION_THROW(invalid_argument, "environment variable ENVMOTION_SIMD='" + e + "': " +
                                              (known ? "this CPU does not support that instruction set"
                                                     : "not a kernel level of this build (compiled: " + names(r.compiled) + ")") +
                                              "; expected one of: " + names(r.available));
    }
    return *chosen;
}

std::string describe() {
    const char* e = override_value();
    std::string s = active().isa;
    s += " (available on this CPU: " + names(registry().available) + "; compiled: " + names(registry().compiled) +
         "; ENVMOTION_SIMD" + (e ? std::string("=") + e : std::string(" unset: the best")) + ")";
    return s;
}

}  // namespace envmotion::nn::dispatch
