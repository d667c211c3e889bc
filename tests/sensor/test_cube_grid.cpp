// CubeGrid: layout and cell order, known answers, and every fast path against the brute-force reference.
// SPDX-License-Identifier: MIT
#include <envmotion/math/obb.hpp>
#include <envmotion/sensor/broad_phase.hpp>
#include <envmotion/sensor/cube_grid.hpp>

#include "test_support.hpp"

#include <array>
#include <cmath>
#include <random>
#include <vector>

using namespace envmotion;
using namespace envmotion::sensor;
using Vf = math::Vec3<float>;
using Box = math::Aabb<float>;
using Grid = DefaultGrid;
using Values = std::array<float, Grid::cell_count>;

namespace {

Values run(const Grid& g, std::span<const Box> boxes, ValueMode m, Kernel k) {
    Values v;
    v.fill(-1.0f);
    g.update(boxes, v, m, k);
    return v;
}
Values run(const Grid& g, const BoxBvh<float>& bvh, ValueMode m, Kernel k) {
    Values v;
    v.fill(-1.0f);
    g.update(bvh, v, m, k);
    return v;
}

/// Independent per-pair reference: math::overlaps on the cell's Obb and Aabb::squared_distance.
Values independent(const Grid& g, std::span<const Box> boxes, ValueMode m) {
    Values v{};
    for (std::size_t i = 0; i < Grid::cell_count; ++i) {
        const math::Obb<float> o = g.cell(i);
        double best = INFINITY;
        for (const auto& b : boxes)
            if (math::overlaps(o, b)) best = std::min(best, double(b.squared_distance(o.center)));
        if (m == ValueMode::binary) {
            v[i] = std::isinf(best) ? 0.0f : 1.0f;
        } else {
            v[i] = std::isinf(best) ? 0.0f : float(std::max(0.0, 1.0 - std::sqrt(best) / double(o.half.norm())));
        }
    }
    return v;
}

std::string show(const Values& v) {
    std::string s;
    for (std::size_t i = 0; i < v.size(); ++i) s += (i % 5 == 0 && i ? " | " : " ") + std::to_string(int(std::lround(v[i] * 100)));
    return s;
}

}  // namespace

TEST_CASE("cube grid: sizes, default layout and documented cell order") {
    static_assert(Grid::cell_count == 50);
    static_assert(CubeGrid<3, 4, 2>::cell_count == 24);
    static_assert(Grid::index(0, 0, 0) == 0 && Grid::index(4, 0, 0) == 4 && Grid::index(0, 1, 0) == 5 &&
                  Grid::index(0, 0, 1) == 25 && Grid::index(4, 4, 1) == 49);
    const Grid g;
    CHECK(g.layout().cell_edge == 0.4f);
    CHECK(g.layout().layers[0].bottom == 1.1f);
    CHECK(g.layout().layers[0].top == 1.5f);
    CHECK(g.layout().layers[1].bottom == 1.5f);
    CHECK(g.layout().layers[1].top == 1.9f);
    // Column 0 = avatar's right (-x), row 0 = rear (-z), layer 0 = bottom.
    CHECK((g.local_center(0) - Vf(-0.8f, 1.3f, -0.8f)).norm() < 1e-6f);
    CHECK((g.local_center(4) - Vf(0.8f, 1.3f, -0.8f)).norm() < 1e-6f);
    CHECK((g.local_center(20) - Vf(-0.8f, 1.3f, 0.8f)).norm() < 1e-6f);
    CHECK((g.local_center(49) - Vf(0.8f, 1.7f, 0.8f)).norm() < 1e-6f);
    CHECK((g.half_extents(7) - Vf(0.2f, 0.2f, 0.2f)).norm() < 1e-7f);
    CHECK(g.axis_count() == 3);  // heading 0: the cell axes are the world axes
    Grid g45;
    g45.place(Placement<float>::from_heading_deg({0, 0, 0}, 45.0f));
    CHECK(g45.axis_count() == 5);
    // Grid bounds at the origin: x, z in [-1, 1], y in [1.1, 1.9].
    CHECK((g.bounds().min - Vf(-1.0f, 1.1f, -1.0f)).norm() < 1e-6f);
    CHECK((g.bounds().max - Vf(1.0f, 1.9f, 1.0f)).norm() < 1e-6f);
}

TEST_CASE("cube grid: invalid layouts are rejected with the field named") {
    Grid::Layout l;
    l.cell_edge = 0.0f;
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(Grid{l}, "GridLayout: cell_edge: expected a finite length > 0, found 0");
    l = {};
    l.layers[1] = {1.9f, 1.5f};
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(Grid{l}, "GridLayout: layers[1]: expected finite bottom < top, found bottom = 1.9, top = 1.5");
}

TEST_CASE("placement: heading convention and exact quarter turns") {
    const auto p0 = Placement<float>::from_heading_deg({0, 0, 0}, 0.0f);
    CHECK(p0.forward() == Vf(0, 0, 1));
    const auto p90 = Placement<float>::from_heading_deg({0, 0, 0}, 90.0f);
    CHECK(p90.forward() == Vf(1, 0, 0));          // heading 90 faces +X
    CHECK(p90.rotation.col(0) == Vf(0, 0, -1));   // the avatar's left is then -Z
    CHECK(p90.heading() == doctest::Approx(math::pi<float> / 2));
    const auto pm90 = Placement<float>::from_heading_deg({0, 0, 0}, -90.0f);
    CHECK(pm90.forward() == Vf(-1, 0, 0));
    const auto p540 = Placement<float>::from_heading_deg({0, 0, 0}, 540.0f);
    CHECK(p540.forward() == Vf(0, 0, -1));
    const auto r90 = Placement<float>::from_heading({0, 0, 0}, math::deg_to_rad(90.0f));
    CHECK(r90.forward() == Vf(1, 0, 0));  // radians: snapped
    const auto p30 = Placement<float>::from_heading_deg({0, 0, 0}, 30.0f);
    CHECK(p30.forward().x() == doctest::Approx(0.5f));
    CHECK(p30.heading() == doctest::Approx(math::deg_to_rad(30.0f)));
    // Cells rotate with the heading: at 90 deg, the front-right cell (col 0, row 4) sits at
    // world x = +0.8 (ahead), z = +0.8 (the avatar's right is +Z when facing +X).
    Grid g;
    g.place(Placement<float>::from_heading_deg({2, 0, 3}, 90.0f));
    CHECK((g.cell(Grid::index(0, 4, 0)).center - Vf(2.8f, 1.3f, 3.8f)).norm() < 1e-6f);
}

TEST_CASE("known answer: empty scene gives all zeros, a box covering everything gives all ones") {
    Grid g;
    const std::vector<Box> none;
    const std::vector<Box> all{{Vf(-10, -1, -10), Vf(10, 5, 10)}};
    for (float h : {0.0f, 45.0f, 90.0f, 123.4f}) {
        g.place(Placement<float>::from_heading_deg({0.3f, 0, -0.2f}, h));
        for (auto m : {ValueMode::binary, ValueMode::graded})
            for (auto k : {Kernel::scalar, Kernel::simd}) {
                for (float v : run(g, none, m, k)) CHECK(v == 0.0f);
                for (float v : run(g, all, m, k)) CHECK(v == 1.0f);
                const BoxBvh<float> bvh_none(none), bvh_all(all);
                for (float v : run(g, bvh_none, m, k)) CHECK(v == 0.0f);
                for (float v : run(g, bvh_all, m, k)) CHECK(v == 1.0f);
            }
    }
}

TEST_CASE("known answer: a ceiling slab from 1.6 m sets exactly the layers reaching above 1.6 m") {
    Grid g;
    const std::vector<Box> slab{{Vf(-20, 1.6f, -20), Vf(20, 3.0f, 20)}};
    for (float h : {0.0f, 45.0f, 90.0f, 200.0f, -33.0f}) {
        g.place(Placement<float>::from_heading_deg({1.5f, 0, -4.0f}, h));
        for (auto k : {Kernel::scalar, Kernel::simd}) {
            const Values v = run(g, slab, ValueMode::binary, k);
            for (std::size_t i = 0; i < Grid::cell_count; ++i)
                CHECK_MESSAGE(v[i] == (Grid::layer_of(i) == 1 ? 1.0f : 0.0f), "heading " << h << " cell " << i);
            // Graded: layer-1 centres (1.7 m) are inside the slab, value 1.
            const Values gr = run(g, slab, ValueMode::graded, k);
            for (std::size_t i = 0; i < Grid::cell_count; ++i) CHECK(gr[i] == (Grid::layer_of(i) == 1 ? 1.0f : 0.0f));
        }
    }
    // Touching counts: a slab whose underside is exactly at the layer boundary 1.5 m touches layer 0.
    const std::vector<Box> touching{{Vf(-20, 1.5f, -20), Vf(20, 3.0f, 20)}};
    g.place(Placement<float>::from_heading_deg({0, 0, 0}, 0.0f));
    for (float v : run(g, touching, ValueMode::binary, Kernel::simd)) CHECK(v == 1.0f);
    // ... and in graded mode the bottom layer reads 1 - 0.2 / (0.2 * sqrt(3)).
    const Values gr = run(g, touching, ValueMode::graded, Kernel::simd);
    CHECK(gr[0] == doctest::Approx(1.0 - 1.0 / std::sqrt(3.0)).epsilon(1e-6));
    CHECK(gr[25] == 1.0f);
}

TEST_CASE("known answer: a wall to the avatar's left moves from the left column to the front row at 90 deg") {
    // Wall along z at x in [0.9, 1.3]: at heading 0 the avatar's left is +x, column 4 spans x 0.6..1.0.
    const std::vector<Box> wall{{Vf(0.9f, 0.0f, -10), Vf(1.3f, 3.0f, 10)}};
    Grid g;
    g.place(Placement<float>::from_heading_deg({0, 0, 0}, 0.0f));
    for (auto k : {Kernel::scalar, Kernel::simd}) {
        const Values v = run(g, wall, ValueMode::binary, k);
        for (std::size_t i = 0; i < Grid::cell_count; ++i)
            CHECK_MESSAGE(v[i] == (Grid::column_of(i) == 4 ? 1.0f : 0.0f), show(v));
    }
    g.place(Placement<float>::from_heading_deg({0, 0, 0}, 90.0f));  // now facing +x: the wall is ahead
    for (auto k : {Kernel::scalar, Kernel::simd}) {
        const Values v = run(g, wall, ValueMode::binary, k);
        for (std::size_t i = 0; i < Grid::cell_count; ++i)
            CHECK_MESSAGE(v[i] == (Grid::row_of(i) == 4 ? 1.0f : 0.0f), show(v));
    }
    // Graded: the wall face at x = 0.9 is 0.1 m from the front-row centres (x = 0.8).
    const Values gr = run(g, wall, ValueMode::graded, Kernel::simd);
    const double r = 0.2 * std::sqrt(3.0);
    CHECK(gr[Grid::index(2, 4, 0)] == doctest::Approx(1.0 - 0.1 / r).epsilon(1e-5));
    CHECK(gr[Grid::index(2, 3, 0)] == 0.0f);
}

TEST_CASE("known answer: 45 degree heading, corner contact decided by the rotated footprint") {
    // One cell grid, edge 1, at the origin rotated 45 deg: its corners reach x = +-sqrt(0.5).
    using G1 = CubeGrid<1, 1, 1, double>;
    G1::Layout l;
    l.cell_edge = 1.0;
    l.layers[0] = {0.0, 1.0};
    G1 g(l);
    g.place(Placement<double>::from_heading_deg({0, 0, 0}, 45.0));
    const double reach = std::sqrt(0.5);
    std::array<double, 1> v;
    const std::vector<math::Aabb<double>> near{{{reach - 1e-9, 0.0, -0.01}, {2.0, 1.0, 0.01}}};
    const std::vector<math::Aabb<double>> far{{{reach + 1e-9, 0.0, -0.01}, {2.0, 1.0, 0.01}}};
    // A box that overlaps the cell's world bounds (the diamond's bounding square) but not the
    // diamond: only the cell's own (rotated) axes separate it.
    const std::vector<math::Aabb<double>> corner{{{0.4, 0.0, 0.4}, {1.0, 1.0, 1.0}}};
    for (auto k : {Kernel::scalar, Kernel::simd}) {
        g.update(near, v, ValueMode::binary, k);
        CHECK(v[0] == 1.0);
        g.update(far, v, ValueMode::binary, k);
        CHECK(v[0] == 0.0);
        g.update(corner, v, ValueMode::binary, k);
        CHECK(v[0] == 0.0);
    }
    CHECK(g.bounds().overlaps(corner[0]));
}

namespace {

struct CaseGen {
    std::mt19937 rng{20261213};
    float uni(float a, float b) { return std::uniform_real_distribution<float>(a, b)(rng); }
    int pick(int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng); }

    Box random_box(const Grid& g) {
        const auto& gb = g.bounds();
        Vf c(uni(gb.min.x() - 1.0f, gb.max.x() + 1.0f), uni(gb.min.y() - 1.0f, gb.max.y() + 1.0f),
            uni(gb.min.z() - 1.0f, gb.max.z() + 1.0f));
        Vf h(uni(0.01f, 1.2f), uni(0.01f, 1.2f), uni(0.01f, 1.2f));
        return {c - h, c + h};
    }
    /// Box whose face lies exactly on a face of a cell's world bounds (exact at quarter turns).
    Box touching_box(const Grid& g) {
        const auto cb = g.cell(std::size_t(pick(int(Grid::cell_count)))).bounds();
        const int axis = pick(3);
        const bool above = pick(2) == 1;
        Vf lo = cb.min - Vf::Constant(uni(0.0f, 0.3f)), hi = cb.max + Vf::Constant(uni(0.0f, 0.3f));
        const float t = uni(0.05f, 0.8f);
        if (above) {
            lo[axis] = cb.max[axis];
            hi[axis] = cb.max[axis] + t;
        } else {
            hi[axis] = cb.min[axis];
            lo[axis] = cb.min[axis] - t;
        }
        return {lo, hi};
    }
    Box inside_cell(const Grid& g) {
        const auto o = g.cell(std::size_t(pick(int(Grid::cell_count))));
        const Vf h = Vf::Constant(uni(0.005f, 0.05f));
        return {o.center - h, o.center + h};
    }
    Box around_cell(const Grid& g) {
        const auto cb = g.cell(std::size_t(pick(int(Grid::cell_count)))).bounds();
        return {cb.min - Vf::Constant(uni(0.001f, 0.5f)), cb.max + Vf::Constant(uni(0.001f, 0.5f))};
    }
    /// Covers the whole grid but one side is pulled in: almost every cell set, not all (exercises
    /// the binary early exit of the SIMD paths, which must not stop one box too early).
    Box almost_all(const Grid& g) {
        Box b = g.bounds().inflated(0.05f);
        const int axis = pick(3);
        if (pick(2)) {
            b.max[axis] = g.bounds().max[axis] - uni(0.01f, 0.3f);
        } else {
            b.min[axis] = g.bounds().min[axis] + uni(0.01f, 0.3f);
        }
        return b;
    }
    Box thin_box(const Grid& g) {
        Box b = random_box(g);
        const int axis = pick(3);
        b.max[axis] = b.min[axis] + 1e-4f;
        return b;
    }
    float heading() {
        switch (pick(5)) {
            case 0: return 0.0f;
            case 1: return 45.0f;
            case 2: return 90.0f;
            case 3: return float(90 * (pick(8) - 4));
            default: return uni(-360.0f, 360.0f);
        }
    }
};

}  // namespace

TEST_CASE("random: brute force == SIMD == broad phase == broad+SIMD, and == per-pair math::overlaps") {
    CaseGen gen;
    Grid g;
    std::size_t cases = 0, set_cells = 0, unset_cells = 0, mismatches = 0, graded_checked = 0;
    for (int c = 0; c < 12000; ++c) {
        const float h = gen.heading();
        g.place(Placement<float>::from_heading_deg({gen.uni(-3, 3), gen.uni(-0.2f, 0.2f), gen.uni(-3, 3)}, h));
        std::vector<Box> boxes;
        const int n = 1 + gen.pick(12);
        for (int b = 0; b < n; ++b) {
            switch (gen.pick(7)) {
                case 0: boxes.push_back(gen.touching_box(g)); break;
                case 5: boxes.push_back(gen.pick(4) == 0 ? gen.almost_all(g) : gen.random_box(g)); break;
                case 1: boxes.push_back(gen.inside_cell(g)); break;
                case 2: boxes.push_back(gen.around_cell(g)); break;
                case 3: boxes.push_back(gen.thin_box(g)); break;
                default: boxes.push_back(gen.random_box(g));
            }
        }
        const BoxBvh<float> bvh(boxes, 1 + std::size_t(gen.pick(4)));
        for (auto m : {ValueMode::binary, ValueMode::graded}) {
            const Values ref = run(g, boxes, m, Kernel::scalar);
            const Values simd = run(g, boxes, m, Kernel::simd);
            const Values broad = run(g, bvh, m, Kernel::scalar);
            const Values broad_simd = run(g, bvh, m, Kernel::simd);
            const Values indep = independent(g, boxes, m);
            for (std::size_t i = 0; i < Grid::cell_count; ++i) {
                if (m == ValueMode::binary) {
                    // Identical, bit for bit.
                    if (simd[i] != ref[i] || broad[i] != ref[i] || broad_simd[i] != ref[i]) ++mismatches;
                    // The per-pair general SAT (independent code): at quarter turns every comparison
                    // is exact; elsewhere the generated contacts are exact only on the world axes.
                    if (indep[i] != ref[i]) ++mismatches;
                    (ref[i] == 1.0f ? set_cells : unset_cells)++;
                } else {
                    // Graded: the same pairs; distances may differ by the sum's rounding only.
                    if (std::abs(simd[i] - ref[i]) > 1e-5f || std::abs(broad[i] - ref[i]) > 1e-5f ||
                        std::abs(broad_simd[i] - ref[i]) > 1e-5f || std::abs(indep[i] - ref[i]) > 1e-5f)
                        ++mismatches;
                    if (ref[i] > 0.0f && ref[i] < 1.0f) ++graded_checked;
                    if (ref[i] < 0.0f || ref[i] > 1.0f) ++mismatches;
                }
            }
            if (mismatches) {
                FAIL("mismatch in case " << c << " heading " << h << " mode " << to_string(m) << "\nref  " << show(ref)
                                         << "\nsimd " << show(simd) << "\nbvh  " << show(broad) << "\nindp " << show(indep));
            }
        }
        ++cases;
    }
    CHECK(cases >= 10000);
    // The generator exercises both outcomes heavily (a test that cannot fail is a defect).
    CHECK(set_cells > 50000);
    CHECK(unset_cells > 50000);
    CHECK(graded_checked > 10000);
}

TEST_CASE("random: full orientation (tilted grid) uses up to 15 axes; fast paths match the reference") {
    CaseGen gen;
    std::normal_distribution<float> nd;
    Grid g;
    std::size_t mismatches = 0, set_cells = 0, max_axes = 0;
    for (int c = 0; c < 2000; ++c) {
        const math::Quat<float> q = math::Quat<float>(nd(gen.rng), nd(gen.rng), nd(gen.rng), nd(gen.rng)).normalized();
        g.place(Placement<float>::from_orientation({gen.uni(-1, 1), 0, gen.uni(-1, 1)}, q));
        max_axes = std::max(max_axes, g.axis_count());
        std::vector<Box> boxes;
        for (int b = 0; b < 6; ++b) boxes.push_back(gen.random_box(g));
        const BoxBvh<float> bvh(boxes);
        const Values ref = run(g, boxes, ValueMode::binary, Kernel::scalar);
        const Values simd = run(g, boxes, ValueMode::binary, Kernel::simd);
        const Values broad = run(g, bvh, ValueMode::binary, Kernel::simd);
        const Values indep = independent(g, boxes, ValueMode::binary);
        for (std::size_t i = 0; i < Grid::cell_count; ++i) {
            if (simd[i] != ref[i] || broad[i] != ref[i] || indep[i] != ref[i]) ++mismatches;
            if (ref[i] == 1.0f) ++set_cells;
        }
    }
    CHECK(mismatches == 0);
    CHECK(max_axes == 15);
    CHECK(set_cells > 10000);
}

TEST_CASE("update allocates nothing and is noexcept") {
    Grid g;
    std::vector<Box> boxes{{Vf(-1, 0, -1), Vf(1, 2, 1)}};
    const BoxBvh<float> bvh(boxes);
    Values v;
    const std::span<const Box> in(boxes);
    const std::span<float, 50> out(v);
    static_assert(noexcept(g.update(in, out)));
    static_assert(noexcept(g.update(bvh, out)));
    const Placement<float> p;
    static_assert(noexcept(g.place(p)));
    static_assert(sizeof(Grid) < 64 * 1024, "the grid's precomputed cell intervals live inline");
}
