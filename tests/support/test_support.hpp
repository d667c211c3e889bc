// Helpers shared by the tests: locating the real data, temp files, rotation assertions.
// SPDX-License-Identifier: MIT
#pragma once

#include <doctest/doctest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>
#include <string>

namespace envmotion::test {

/// The data folder: $ENVMOTION_DATA_DIR if set, else the CMake cache value.
inline std::filesystem::path data_dir() {
    if (const char* env = std::getenv("ENVMOTION_DATA_DIR"); env && *env) return env;
    return ENVMOTION_TEST_DATA_DIR;
}

inline bool under_ci() {
    const char* ci = std::getenv("CI");
    return ci && std::string(ci) == "true";
}

/// Path of a file under the data folder, or nullopt when it is missing. Under CI=true a missing
/// file fails the current test loudly; elsewhere the test reports the skip and returns.
inline std::optional<std::filesystem::path> data_file(const std::string& relative) {
    auto p = data_dir() / relative;
    if (std::filesystem::exists(p)) return p;
    if (under_ci()) {
        FAIL("required data file missing under CI=true: " << p.string()
                                                          << " (set ENVMOTION_DATA_DIR)");
    } else {
        MESSAGE("skipping: data file not found: " << p.string() << " (set ENVMOTION_DATA_DIR)");
    }
    return std::nullopt;
}

#define ENVMOTION_REQUIRE_DATA(var, relative)                         \
    auto var##_opt = ::envmotion::test::data_file(relative);          \
    if (!var##_opt) return;                                           \
    const std::filesystem::path var = *var##_opt

/// A fresh folder under the test binary dir for files a test writes.
inline std::filesystem::path temp_dir(const std::string& name) {
    auto p = std::filesystem::path(ENVMOTION_TEST_BINARY_DIR) / "tmp" / name;
    std::filesystem::remove_all(p);
    std::filesystem::create_directories(p);
    return p;
}

inline void write_text(const std::filesystem::path& p, const std::string& text) {
    std::ofstream f(p, std::ios::binary);
    f << text;
}

inline std::string read_text(const std::filesystem::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

/// A path in the source tree (tests/.. = the repository root), e.g. "examples/models/default.emw".
inline std::string repo_path(const std::string& relative) {
#ifdef ENVMOTION_TEST_SOURCE_DIR
    return (std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / relative).string();
#else
    return relative;
#endif
}

/// Index of a joint that must exist (a skeleton's find() returns an optional).
template <class Skeleton>
std::size_t joint_index(const Skeleton& s, const char* name) {
    const auto j = s.find(name);
    REQUIRE_MESSAGE(j.has_value(), "no joint named " << name);
    return *j;
}

/// A rotation drawn uniformly (normalised 4-D Gaussian).
template <class Rng>
Eigen::Quaterniond random_rotation(Rng& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
}

/// Angle in radians between two rotations (q and -q are the same rotation). Written
/// independently of math::geodesic_angle (chord form, accurate near 0 and near pi).
template <class T>
T quat_angle(const Eigen::Quaternion<T>& a, const Eigen::Quaternion<T>& b) {
    const auto an = a.normalized().coeffs();
    auto bn = b.normalized().coeffs();
    if (an.dot(bn) < T(0)) bn = -bn;
    return T(4) * std::atan2((an - bn).norm(), (an + bn).norm());
}

}  // namespace envmotion::test

/// CHECK that two quaternions are the same rotation within tol radians (accepts q and -q).
#define ENVMOTION_CHECK_QUAT_EQ(a, b, tol) \
    CHECK_MESSAGE(::envmotion::test::quat_angle((a), (b)) <= (tol), "rotations differ: " \
                  << (a).coeffs().transpose() << " vs " << (b).coeffs().transpose())

/// REQUIRE that code throws an envmotion error whose what() contains `text`.
/// In the -fno-exceptions test binary (tests/no_exceptions) the check compiles to nothing, like
/// doctest's own CHECK_THROWS there: `expr` is never run (it would abort), only referenced.
#ifdef DOCTEST_CONFIG_NO_EXCEPTIONS
#define ENVMOTION_CHECK_THROWS_WITH_SUBSTR(expr, text) \
    static_cast<void>([&] {                            \
        static_cast<void>(expr);                       \
        static_cast<void>(text);                       \
    })
#else
#define ENVMOTION_CHECK_THROWS_WITH_SUBSTR(expr, text)                                   \
    do {                                                                                 \
        bool thrown_ = false;                                                            \
        try {                                                                            \
            static_cast<void>(expr);                                                     \
        } catch (const ::envmotion::error& e_) {                                         \
            thrown_ = true;                                                              \
            CHECK_MESSAGE(std::string(e_.what()).find(text) != std::string::npos,        \
                          "message was: " << std::string(e_.what()) << "\nexpected to contain: " << text); \
        }                                                                                \
        CHECK_MESSAGE(thrown_, "no envmotion::error thrown, expected: " << text);         \
    } while (0)
#endif
