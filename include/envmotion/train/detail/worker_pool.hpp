// The trainer's worker pool: envmotion::detail::WorkerPool (shared with the runtime's threaded steps).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_DETAIL_WORKER_POOL_HPP
#define ENVMOTION_TRAIN_DETAIL_WORKER_POOL_HPP

#include <envmotion/detail/worker_pool.hpp>

namespace envmotion::train::detail {
using envmotion::detail::SpinBarrier;
using envmotion::detail::split_range;
using envmotion::detail::WorkerPool;
}  // namespace envmotion::train::detail

#endif
