// Counts every heap allocation of a test binary: global operator new (all forms) replaced.
// Include in exactly ONE translation unit of a binary; read g_allocations around the code under test.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TEST_ALLOC_COUNTER_HPP
#define ENVMOTION_TEST_ALLOC_COUNTER_HPP

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

inline std::atomic<std::size_t> g_allocations{0};

// ThreadSanitizer's runtime defines the global operator new / delete itself (non-replaceable in a
// static link): there the counter stays 0 and ENVMOTION_TEST_ALLOCATIONS_COUNTED is 0, so a check
// can say it did not count. The allocation checks run in the other configurations.
#if defined(__SANITIZE_THREAD__)
#define ENVMOTION_TEST_ALLOCATIONS_COUNTED 0
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define ENVMOTION_TEST_ALLOCATIONS_COUNTED 0
#endif
#endif
#ifndef ENVMOTION_TEST_ALLOCATIONS_COUNTED
#define ENVMOTION_TEST_ALLOCATIONS_COUNTED 1
#endif

// The replacements below pair malloc/aligned_alloc with free on purpose; GCC's heuristic
// -Wmismatched-new-delete does not know that operator new is replaced here.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

#if ENVMOTION_TEST_ALLOCATIONS_COUNTED
// Every allocation of the program goes through these replacements (sized, aligned, nothrow
// and array forms all end here), so a step that allocated anything would be counted.
void* operator new(std::size_t n) {
    ++g_allocations;
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
    ++g_allocations;
    return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void* operator new(std::size_t n, std::align_val_t a) {
    ++g_allocations;
    const std::size_t al = static_cast<std::size_t>(a);
    if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
#endif

#endif
