// A fixed set of threads that run one job together, with a reusable barrier (the trainer's parallel
// regions, nn::ParallelLstmDense's split step, runtime::Crowd's threads over avatars).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_DETAIL_WORKER_POOL_HPP
#define ENVMOTION_DETAIL_WORKER_POOL_HPP

#include <envmotion/config.hpp>

#include <atomic>
#include <cstddef>
#include <functional>
#include <thread>
#include <utility>
#include <vector>

namespace envmotion::detail {

/// Barrier for a fixed number of threads, reusable. Spins briefly, then blocks on the
/// generation counter (C++20 atomic wait), so it costs little when the other cores are busy.
class SpinBarrier {
public:
    explicit SpinBarrier(std::size_t n) noexcept : n_(n) {}

    void arrive_and_wait() noexcept {
        if (n_ <= 1) return;
        const unsigned gen = gen_.load(std::memory_order_acquire);
        if (count_.fetch_add(1, std::memory_order_acq_rel) + 1 == n_) {
            count_.store(0, std::memory_order_relaxed);
            gen_.fetch_add(1, std::memory_order_acq_rel);
            gen_.notify_all();
            return;
        }
        for (int i = 0; i < 4000; ++i)
            if (gen_.load(std::memory_order_acquire) != gen) return;
        while (gen_.load(std::memory_order_acquire) == gen) gen_.wait(gen, std::memory_order_acquire);
    }

private:
    std::size_t n_;
    std::atomic<std::size_t> count_{0};
    std::atomic<unsigned> gen_{0};
};

/// `threads` threads in all: the caller of run() is thread 0, the pool owns threads - 1 more.
/// run(f) calls f(tid) once on every thread and returns when all have finished; inside f the
/// threads may meet at barrier(). Jobs must not throw (the trainer's kernels are noexcept).
/// run() allocates nothing: a caller on a hot path keeps its std::function alive and passes it
/// again each time (nn::ParallelLstmDense, runtime::Crowd).
class WorkerPool {
public:
    explicit WorkerPool(std::size_t threads) : n_(threads == 0 ? 1 : threads), barrier_(n_) {
        for (std::size_t t = 1; t < n_; ++t) workers_.emplace_back([this, t] { loop(t); });
    }
    WorkerPool(const WorkerPool&) = delete;
    WorkerPool& operator=(const WorkerPool&) = delete;
    ~WorkerPool() {
        stop_.store(true, std::memory_order_release);
        epoch_.fetch_add(1, std::memory_order_acq_rel);
        epoch_.notify_all();
        for (auto& w : workers_) w.join();
    }

    std::size_t size() const noexcept { return n_; }

    /// Runs f(tid) for tid in [0, size()) concurrently.
    void run(const std::function<void(std::size_t)>& f) {
        if (n_ == 1) {
            f(0);
            return;
        }
        job_ = &f;
        done_.store(0, std::memory_order_relaxed);
        epoch_.fetch_add(1, std::memory_order_acq_rel);
        epoch_.notify_all();
        f(0);
        std::size_t d = done_.load(std::memory_order_acquire);
        for (int i = 0; i < 4000 && d != n_ - 1; ++i) d = done_.load(std::memory_order_acquire);
        while (d != n_ - 1) {
            done_.wait(d, std::memory_order_acquire);
            d = done_.load(std::memory_order_acquire);
        }
        job_ = nullptr;
    }

    /// All threads of the running job meet here.
    void barrier() noexcept { barrier_.arrive_and_wait(); }

private:
    void loop(std::size_t tid) {
        unsigned seen = 0;
        for (;;) {
            unsigned e = epoch_.load(std::memory_order_acquire);
            for (int i = 0; i < 4000 && e == seen; ++i) e = epoch_.load(std::memory_order_acquire);
            while (e == seen) {
                epoch_.wait(seen, std::memory_order_acquire);
                e = epoch_.load(std::memory_order_acquire);
            }
            seen = e;
            if (stop_.load(std::memory_order_acquire)) return;
            (*job_)(tid);
            done_.fetch_add(1, std::memory_order_acq_rel);
            done_.notify_all();
        }
    }

    std::size_t n_;
    SpinBarrier barrier_;
    std::vector<std::thread> workers_;
    const std::function<void(std::size_t)>* job_ = nullptr;
    std::atomic<unsigned> epoch_{0};
    std::atomic<std::size_t> done_{0};
    std::atomic<bool> stop_{false};
};

/// [begin, end) of part `p` of `n` items split into `parts` contiguous ranges whose boundaries
/// are multiples of `align` where possible (so SIMD blocks start aligned).
inline std::pair<std::size_t, std::size_t> split_range(std::size_t n, std::size_t parts, std::size_t p,
                                                       std::size_t align = 1) noexcept {
    auto edge = [&](std::size_t q) {
        if (q >= parts) return n;
        std::size_t e = n * q / parts;
        if (align > 1 && n >= parts * align) e = (e + align / 2) / align * align;
        return e < n ? e : n;
    };
    return {edge(p), edge(p + 1)};
}

}  // namespace envmotion::detail

#endif
