// BoxBvh: every query equals the brute-force list, each box exactly once.
// SPDX-License-Identifier: MIT
#include <envmotion/sensor/broad_phase.hpp>

#include "test_support.hpp"

#include <algorithm>
#include <random>
#include <vector>

using namespace envmotion;
using Vf = math::Vec3<float>;
using Box = math::Aabb<float>;

namespace {
std::vector<Box> random_boxes(std::mt19937& rng, std::size_t n, float world, float max_half) {
    std::uniform_real_distribution<float> p(-world, world), h(0.001f, max_half);
    std::vector<Box> v;
    for (std::size_t i = 0; i < n; ++i) {
        const Vf c(p(rng), p(rng) * 0.2f, p(rng)), e(h(rng), h(rng), h(rng));
        v.push_back({c - e, c + e});
    }
    return v;
}
}  // namespace

TEST_CASE("bvh: queries equal brute force on random scenes (10,000 queries)") {
    std::mt19937 rng(5);
    std::size_t total_hits = 0, queries = 0;
    for (std::size_t n : {0u, 1u, 2u, 7u, 100u, 1000u, 5000u}) {
        for (std::size_t leaf : {1u, 4u, 16u}) {
            auto boxes = random_boxes(rng, n, 20.0f, 2.0f);
            // Duplicates and touching boxes stress ties in the median split.
            if (n > 10) {
                boxes[3] = boxes[2];
                boxes[4] = {boxes[2].max, boxes[2].max + Vf(1, 1, 1)};
            }
            const sensor::BoxBvh<float> bvh(boxes, leaf);
            CHECK(bvh.size() == n);
            if (n) CHECK(bvh.depth() <= std::size_t(std::ceil(std::log2(double(n)))) + 1);
            std::uniform_real_distribution<float> p(-22, 22), h(0.0f, 3.0f);
            for (int q = 0; q < 480; ++q) {
                const Vf c(p(rng), p(rng) * 0.2f, p(rng)), e(h(rng), h(rng), h(rng));
                Box region{c - e, c + e};
                if (q % 10 == 0 && n) region = {boxes[std::size_t(q) % n].max, boxes[std::size_t(q) % n].max + e};  // touching
                std::vector<std::size_t> expect, got;
                for (std::size_t i = 0; i < n; ++i)
                    if (boxes[i].overlaps(region)) expect.push_back(i);
                const std::size_t visited = bvh.query(region, [&](const Box& b, std::size_t i) {
                    CHECK(b.min == boxes[i].min);
                    got.push_back(i);
                });
                std::sort(got.begin(), got.end());
                CHECK(visited == got.size());
                CHECK(got == expect);  // same set, each index exactly once
                total_hits += got.size();
                ++queries;
            }
        }
    }
    CHECK(queries >= 10000);
    CHECK(total_hits > 10000);
}

TEST_CASE("bvh: bad input is rejected") {
    const std::vector<Box> bad{{Vf(0, 0, 0), Vf(1, 1, 1)}, {Vf(0, 0, 0), Vf(0, 1, 1)}};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(sensor::BoxBvh<float>(bad), "BoxBvh: box 1: expected finite corners with min < max");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(sensor::BoxBvh<float>(std::span<const Box>(bad.data(), 1), 0),
                                       "BoxBvh: expected leaf_size >= 1, found 0");
}
