// A consumer program: uses envmotion through its public include paths and checks known answers
// that touch each dependency the exported target must bring along (Eigen, nlohmann/json, xsimd).
// It includes a few headers, not the umbrella (21 CPU s to compile here against 3 s: the umbrella
// is compiled by add_subdirectory's consumer_umbrella.cpp and by the header checks).
// SPDX-License-Identifier: MIT
#include <envmotion/io/scene_json.hpp>
#include <envmotion/math/euler.hpp>
#include <envmotion/nn/lstm.hpp>
#include <envmotion/version.hpp>

#include <cmath>
#include <cstdio>

int main() {
    using namespace envmotion;
    // 90 degrees about Z maps +X to +Y (Eigen).
    const auto q = math::from_euler<double>({90.0, 0.0, 0.0}, math::EulerOrder::ZYX, math::AngleUnit::degrees);
    const Eigen::Vector3d y = q * Eigen::Vector3d::UnitX();
    if (std::abs(y.y() - 1.0) > 1e-12) {
        std::puts("consumer: wrong rotation");
        return 1;
    }
    // A scene from JSON (nlohmann/json).
    const auto scene = io::parse_scene_json<float>(R"({"boxes": [{"name": "slab", "min": [-1, 1.3, 0], "max": [1, 1.5, 2]}]})",
                                                   "consumer.json");
    if (scene.size() != 1 || scene.name(0) != "slab") {
        std::puts("consumer: wrong scene");
        return 1;
    }
    std::printf("consumer OK, envmotion %s, SIMD kernels %s\n", version::string, ENVMOTION_HAS_XSIMD ? "xsimd" : "scalar");
    return 0;
}
