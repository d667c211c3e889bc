// AvatarDriver: equals a manual composition of the parts frame by frame; shared models; held
// values for bad input; paths; pose sources.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>
#include <envmotion/io/csv.hpp>
#include <envmotion/nn/dynamic_lstm_dense.hpp>
#include <envmotion/runtime/drive.hpp>

#include "test_support.hpp"

#include <cmath>
#include <limits>
#include <vector>

namespace em = envmotion;
namespace rt = envmotion::runtime;
using em::math::Quat;
using em::math::Vec3;

namespace {

std::filesystem::path default_model() { return std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "fast.emw"; }
std::filesystem::path nosensor_model() { return std::filesystem::path(ENVMOTION_TEST_SOURCE_DIR) / ".." / "examples" / "models" / "nosensor.emw"; }

em::sensor::Scene<double> ceiling_scene() {
    em::sensor::Scene<double> s;
    s.add("low_ceiling", em::math::Aabb<double>::from_min_max({-1.05, 1.25, 1.6}, {1.05, 2.6, 3.2}));
    s.add("wall", em::math::Aabb<double>::from_min_max({1.05, 0.0, -1.0}, {1.25, 2.6, 8.0}));
    return s;
}

/// The driver's computation written out from the parts, with the reference network loops.
struct ManualDriver {
    em::io::ModelFile mf;
    em::nn::DynamicLstmDense net;
    std::shared_ptr<const rt::DriverModel> dm;  // only for the skeleton and layout it parsed
    rt::Sensor grid;
    std::vector<Quat<float>> rot;
    std::vector<Vec3<float>> trans;
    std::vector<em::math::Transform<float>> world;
    std::vector<rt::RootMotion> roots;  // the root stream so far (locomotion inputs)

    explicit ManualDriver(const std::filesystem::path& file)
        : mf(em::io::read_model_file(file)), net(mf.params), dm(rt::DriverModel::from_file(mf, file.string(), rt::NetworkKernel::reference)),
          grid(dm->sensor_layout), rot(dm->joints()), trans(dm->joints()), world(dm->joints()) {}

    void step(const rt::UpperBodyFrame& in, const rt::RootMotion& root, const em::sensor::Scene<double>& scene) {
        const auto& md = mf.metadata;
        std::vector<float> x(51);
        em::input::encode_upper_body<float>(std::span<const Quat<float>, 17>(in.rotations), std::span<float>(x), md.rotation_encoding);
        if (dm->with_sensor) {
            std::array<float, 50> cells{};
            std::vector<em::math::Aabb<float>> boxes;
            for (const auto& b : scene.boxes()) boxes.push_back(em::math::Aabb<float>::from_min_max(b.min.cast<float>(), b.max.cast<float>()));
            grid.place(em::sensor::Placement<float>::from_heading(Vec3<float>(root.position.x(), 0.0f, root.position.z()), root.heading));
            grid.update(std::span<const em::math::Aabb<float>>(boxes), std::span<float, 50>(cells), em::sensor::ValueMode::binary,
                        em::sensor::Kernel::scalar);
            x.insert(x.end(), cells.begin(), cells.end());
        }
        // Locomotion inputs written out: velocity over the last min(6, n - 1) frames, the given
        // look-ahead, turned into the heading frame with Eigen, ceiling columns by brute force.
        roots.push_back(root);
        if (!dm->locomotion_features.empty()) {
            const std::size_t n = roots.size(), k = std::min<std::size_t>(6, n - 1);
            const Quat<float> unheading(Eigen::AngleAxis<float>(-root.heading, Vec3<float>::UnitY()));
            Vec3<float> v = Vec3<float>::Zero();
            float turn = 0.0f;
            if (k > 0) {
                v = (root.position - roots[n - 1 - k].position) * (30.0f / static_cast<float>(k));
                turn = (root.heading - roots[n - 1 - k].heading) * (30.0f / static_cast<float>(k));  // clip headings are unwrapped
            }
            v.y() = 0.0f;
            const Vec3<float> vl = unheading * v;
            std::array<float, 12> all{vl.z(), vl.x(), turn};
            for (std::size_t i = 0; i < 3; ++i) {
                Vec3<float> a = (*root.ahead)[i] - root.position;
                a.y() = 0.0f;
                const Vec3<float> al = unheading * a;
                all[3 + 2 * i] = al.x();
                all[4 + 2 * i] = al.z();
                const Vec3<float> c = (*root.ahead)[i];
                const float top = dm->standing_head_top;
                bool hit = false;
                for (const auto& b : scene.boxes())
                    hit = hit || (b.min.x() <= c.x() + 0.2 && b.max.x() >= c.x() - 0.2 && b.min.z() <= c.z() + 0.2 && b.max.z() >= c.z() - 0.2 &&
                                  b.min.y() <= top + 0.1 && b.max.y() >= top - 0.35);
                all[9 + i] = hit ? 1.0f : 0.0f;
            }
            for (auto feature : dm->locomotion_features) x.push_back(all[static_cast<std::size_t>(feature)]);
        }
        for (std::size_t k = 0; k < x.size(); ++k) x[k] = (x[k] - md.input_mean[k]) / md.input_std[k];
        const auto y = net.step(x);
        std::vector<float> out(y.size());
        for (std::size_t k = 0; k < y.size(); ++k) out[k] = y[k] * md.output_std[k] + md.output_mean[k];
        const auto& s = *dm->skeleton;
        for (std::size_t j = 0; j < s.size(); ++j) {
            rot[j] = em::math::decode_rotation<float>(std::span<const float>(out.data() + 3 * j, 3), md.rotation_encoding);
            trans[j] = s.offset(j);
        }
        rot[0] = Quat<float>(Eigen::AngleAxis<float>(root.heading, Vec3<float>::UnitY())) * rot[0];
        trans[0] = Vec3<float>(root.position.x(), out[dm->root_height_channel], root.position.z());
        // Naive recursive FK.
        for (std::size_t j = 0; j < s.size(); ++j) {
            em::math::Transform<float> w{rot[j], trans[j]};
            for (int p = s.parent(j); p >= 0; p = s.parent(static_cast<std::size_t>(p)))
                w = em::math::Transform<float>{rot[static_cast<std::size_t>(p)], trans[static_cast<std::size_t>(p)]} * w;
            world[j] = w;
        }
        // Ground contact: lowest foot joint into [0, 0.10] m.
        float low = 1e9f;
        for (const char* f : {"LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"}) low = std::min(low, world[*s.find(f)].translation.y());
        const float shift = low < 0.0f ? -low : (low > 0.10f ? 0.10f - low : 0.0f);
        for (auto& w : world) w.translation.y() += shift;
    }
};

}  // namespace

TEST_CASE("DriverModel reads the shipped model: skeleton, normalisation, sensor layout") {
    const auto m = rt::DriverModel::load(default_model());
    // The shipped default takes the 12 locomotion inputs after pose + sensor and predicts the two
    // foot contacts after the root height (examples/models/README.md).
    CHECK(m->input_size() == 101 + 12);
    CHECK(m->output_size() == 94 + 2);
    CHECK(m->locomotion_offset == 101);
    CHECK(m->has_contacts);
    CHECK(m->root_height_channel == 93);
    CHECK(m->joints() == 31);
    CHECK(m->with_sensor);
    CHECK(m->skeleton->name(0) == "Hips");
    CHECK(m->network->kernel() == "compiled 113x256x96 simd bf16");
    // The layout is the one the dataset calibrated to the standing head top (known formula).
    const auto mf = em::io::read_model_file(default_model());
    const double head_top = mf.metadata.extra["standing_head_top"].get<double>();
    const auto want = em::dataset::sensor_layout_for_head_top(head_top);
    CHECK(m->sensor_layout.layers[0].bottom == doctest::Approx(want.layers[0].bottom).epsilon(1e-6));
    CHECK(m->sensor_layout.layers[1].top == doctest::Approx(want.layers[1].top).epsilon(1e-6));
    CHECK(m->standing_head_height == doctest::Approx(head_top - 0.086).epsilon(1e-5));
    const auto n = rt::DriverModel::load(nosensor_model());
    CHECK(n->input_size() == 51);
    CHECK_FALSE(n->with_sensor);
}

TEST_CASE("the driver equals the parts composed by hand, frame by frame (real clip through the operator)") {
    ENVMOTION_REQUIRE_DATA(bvh, "mocap/cmu/05_01.bvh");
    auto src = rt::upper_body_from_bvh(bvh);
    const auto path = *src.root_path();
    const auto scene = ceiling_scene();
    for (auto kernel : {rt::NetworkKernel::automatic, rt::NetworkKernel::reference}) {
        const auto mf = em::io::read_model_file(default_model());
        rt::DriverOptions plain;  // the post-network stages off: the manual composition has none of them
        plain.smoothing.enabled = plain.foot_lock.enabled = plain.clearance.enabled = false;
        rt::AvatarDriver d(rt::DriverModel::from_file(mf, "default", kernel), plain);
        d.set_scene(std::make_shared<const rt::SceneIndex>(scene));
        ManualDriver manual(default_model());
        float worst = 0.0f;
        std::size_t sensor_frames = 0;
        rt::UpperBodyFrame in;
        src.rewind();
        std::size_t f = 0;
        while (src.next(in)) {
            const auto root = path.at_with_lookahead(static_cast<double>(f) / src.fps());
            const auto& p = d.step(in, root);
            manual.step(in, root, scene);
            for (std::size_t j = 0; j < manual.world.size(); ++j) worst = std::max(worst, (p.world[j].translation - manual.world[j].translation).norm());
            sensor_frames += (p.flags & rt::sensor_on) ? 1 : 0;
            ++f;
        }
        INFO("kernel " << d.model().network->kernel() << ", frames " << f);
        CHECK(f == src.data().size());
        CHECK(sensor_frames > 10);  // the ceiling is seen
        CHECK(sensor_frames < f);   // and not everywhere
        // Reference loops: the same arithmetic (bit-level up to FK order); SIMD bf16: summation order only.
        CHECK(worst < (kernel == rt::NetworkKernel::reference ? 1e-5f : 5e-4f));
    }
}

TEST_CASE("many avatars share one model: interleaved drivers equal separate runs") {
    const auto m = rt::DriverModel::load(default_model());
    rt::AvatarDriver a(m), b(m), a2(m);
    rt::UpperBodyFrame fa, fb;
    std::vector<Vec3<float>> ra, rb;
    for (int t = 0; t < 40; ++t) {
        fa.rotations[5] = Quat<float>(Eigen::AngleAxis<float>(0.02f * static_cast<float>(t), Vec3<float>::UnitX()));
        fb.rotations[9] = Quat<float>(Eigen::AngleAxis<float>(-0.03f * static_cast<float>(t), Vec3<float>::UnitZ()));
        const auto& pa = a.step(fa, {});
        ra.push_back(pa.world[5].translation);
        b.step(fb, {});
    }
    for (int t = 0; t < 40; ++t) {
        fa.rotations[5] = Quat<float>(Eigen::AngleAxis<float>(0.02f * static_cast<float>(t), Vec3<float>::UnitX()));
        const auto& p = a2.step(fa, {});
        CHECK((p.world[5].translation - ra[static_cast<std::size_t>(t)]).norm() == 0.0f);
    }
    CHECK(a.model_ptr().get() == b.model_ptr().get());
}

TEST_CASE("bad per-frame input never reaches the pose: NaN, Inf, missing joints, bad root") {
    const auto m = rt::DriverModel::load(default_model());
    rt::AvatarDriver d(m);
    d.set_scene(std::make_shared<const rt::SceneIndex>(ceiling_scene()));
    rt::UpperBodyFrame good;
    good.rotations[7] = Quat<float>(Eigen::AngleAxis<float>(0.4f, Vec3<float>::UnitZ()));
    for (int t = 0; t < 5; ++t) d.step(good, {});
    auto finite_pose = [](const rt::FullBodyPose& p) {
        for (const auto& w : p.world)
            if (!w.translation.allFinite() || !w.rotation.coeffs().allFinite()) return false;
        return std::isfinite(p.head_height);
    };
    // A reference driver sees the last good rotation where the bad one was.
    rt::AvatarDriver ref(m);
    ref.set_scene(d.scene());
    for (int t = 0; t < 5; ++t) ref.step(good, {});

    rt::UpperBodyFrame bad = good;
    bad.rotations[7] = Quat<float>(std::numeric_limits<float>::quiet_NaN(), 0, 0, 0);
    bad.rotations[3] = Quat<float>(std::numeric_limits<float>::infinity(), 0, 0, 0);
    bad.confidence[12] = 0.0f;  // missing
    bad.rotations[12] = Quat<float>(Eigen::AngleAxis<float>(2.0f, Vec3<float>::UnitX()));
    const auto& p = d.step(bad, {});
    CHECK(finite_pose(p));
    CHECK((p.flags & rt::input_held) != 0);
    CHECK(p.held_inputs == ((1u << 7) | (1u << 3) | (1u << 12)));
    const auto& q = ref.step(good, {});
    for (std::size_t j = 0; j < p.world.size(); ++j) CHECK((p.world[j].translation - q.world[j].translation).norm() == 0.0f);

    // Root motion with NaN: the last good root is used.
    rt::RootMotion nan_root;
    nan_root.position.x() = std::numeric_limits<float>::quiet_NaN();
    const auto& r = d.step(good, nan_root);
    CHECK(finite_pose(r));
    CHECK((r.flags & rt::root_held) != 0);
    CHECK(r.world[0].translation.x() == 0.0f);
    // Non-unit quaternion (scaled by 3) counts as bad too.
    rt::UpperBodyFrame scaled = good;
    scaled.rotations[2].coeffs() *= 3.0f;
    CHECK((d.step(scaled, {}).held_inputs & (1u << 2)) != 0);
}

TEST_CASE("empty scenes and huge scene coordinates") {
    const auto m = rt::DriverModel::load(default_model());
    rt::AvatarDriver d(m);  // no scene set: empty
    const auto& p0 = d.step(rt::UpperBodyFrame{}, {});
    for (float c : p0.sensor) CHECK(c == 0.0f);
    CHECK((p0.flags & rt::sensor_on) == 0);
    // Boxes far away (1e7 m) and a huge box around a far avatar: no crash, the right cells.
    em::sensor::Scene<double> far;
    far.add("far", em::math::Aabb<double>::from_min_max({1e7, 0, 1e7}, {1e7 + 1, 3, 1e7 + 1}));
    far.add("huge_ceiling", em::math::Aabb<double>::from_min_max({-1e9, 1.6, 5e5}, {1e9, 1e9, 1e9}));
    d.set_scene(std::make_shared<const rt::SceneIndex>(far));
    const auto& p1 = d.step(rt::UpperBodyFrame{}, {});
    for (float c : p1.sensor) CHECK(c == 0.0f);
    rt::RootMotion there;
    there.position = Vec3<float>(0.0f, 0.0f, 6e5f);
    const auto& p2 = d.step(rt::UpperBodyFrame{}, there);
    std::size_t on = 0;
    for (std::size_t i = 0; i < 50; ++i) on += p2.sensor[i] > 0 ? 1 : 0;
    CHECK(on == 25);  // the upper layer (1.48-1.88 m) overlaps the ceiling from 1.6 m; the lower does not
    for (std::size_t i = 25; i < 50; ++i) CHECK(p2.sensor[i] == 1.0f);
    for (const auto& w : p2.world) CHECK(w.translation.allFinite());
    CHECK_THROWS_AS(rt::SceneIndex({em::math::Aabb<float>::from_min_max({0, 0, 0}, {1, std::numeric_limits<float>::infinity(), 1})}, 0.0),
                    em::invalid_argument);
}

TEST_CASE("forced sensor: the counterfactual switch") {
    const auto m = rt::DriverModel::load(default_model());
    rt::AvatarDriver d(m);
    d.set_scene(std::make_shared<const rt::SceneIndex>(ceiling_scene()));
    rt::RootMotion under;
    under.position = Vec3<float>(0, 0, 2.4f);
    CHECK((d.step(rt::UpperBodyFrame{}, under).flags & rt::sensor_on) != 0);
    d.force_sensor(0.0f);
    CHECK((d.step(rt::UpperBodyFrame{}, under).flags & rt::sensor_on) == 0);
    d.force_sensor(std::nullopt);
    CHECK((d.step(rt::UpperBodyFrame{}, under).flags & rt::sensor_on) != 0);
}

TEST_CASE("step_kinect equals the adapter followed by step") {
    const auto m = rt::DriverModel::load(default_model());
    rt::AvatarDriver a(m), b(m);
    em::input::KinectAdapter<float> adapter;
    em::input::UpperBodyPose<float> pose;
    std::array<Quat<float>, 17> rots;
    rots.fill(Quat<float>::Identity());
    rots[6] = Quat<float>(Eigen::AngleAxis<float>(0.7f, Vec3<float>::UnitZ()));
    em::skeleton::KinectBody<float> body;
    em::input::kinect_body_from_pose<float>(adapter, std::span<const Quat<float>, 17>(rots), Vec3<float>(0, 0.5f, 0), false, body);
    body.states[3] = em::skeleton::TrackingState::not_tracked;  // a missing joint on the way
    const std::span<const Vec3<float>, 25> pos(body.positions);
    const std::span<const em::skeleton::TrackingState, 25> st(body.states);
    const auto& pa = a.step_kinect(pos, st, {});
    adapter.solve(pos, st, {}, pose);
    rt::UpperBodyFrame f;
    f.rotations = pose.rotations;
    f.confidence = pose.confidence;
    const auto& pb = b.step(f, {});
    for (std::size_t j = 0; j < pa.world.size(); ++j) CHECK((pa.world[j].translation - pb.world[j].translation).norm() == 0.0f);
}

TEST_CASE("root paths: straight, polyline, samples and the --path syntax") {
    const auto s = rt::parse_path_spec("straight:1.5");
    CHECK(s.at(2.0).position.z() == doctest::Approx(3.0));
    CHECK(s.at(2.0).heading == 0.0f);
    const auto h = rt::parse_path_spec("straight:1:90");
    CHECK(h.at(1.0).position.x() == doctest::Approx(1.0));
    CHECK(h.at(1.0).position.z() == doctest::Approx(0.0).epsilon(1e-6));
    const auto p = rt::parse_path_spec("polyline:1:0,0;0,4;3,4");
    CHECK(p.length() == doctest::Approx(7.0));
    CHECK(p.at(2.0).position.z() == doctest::Approx(2.0));
    CHECK(p.at(2.0).heading == doctest::Approx(0.0));
    CHECK(p.at(6.0).position.x() == doctest::Approx(2.0));
    CHECK(p.at(6.0).heading == doctest::Approx(3.14159265 / 2).epsilon(1e-5));
    CHECK(p.at(4.0).heading == doctest::Approx(3.14159265 / 4).epsilon(1e-4));  // corner: halfway round
    CHECK(p.at(100.0).position.x() == doctest::Approx(3.0));                     // stops at the end
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::parse_path_spec("straight:fast"), "--path 'straight:fast': SPEED: expected a number, found 'fast'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::parse_path_spec("polyline:1:0,0"), "expected at least 2 waypoints, found 1");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::parse_path_spec("polyline:1:0,0;0"), "waypoint 1: expected X,Z, found '0'");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::parse_path_spec("circle:1"), "expected straight:SPEED[:HEADING_DEG] or polyline");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::parse_path_spec("polyline:1:0,0;0,0"), "waypoints 0 and 1 coincide");
}

TEST_CASE("recorded upper-body CSV: round trip through the kinect-convert schema, and clear errors") {
    const auto dir = envmotion::test::temp_dir("runtime_csv");
    em::io::CsvTable t;
    t.columns = {"frame", "time"};
    const auto& names = em::skeleton::joint_sets::kinect_v2_upper.names;
    for (std::size_t j = 0; j < 17; ++j)
        for (int k = 0; k < 3; ++k) t.columns.push_back(std::string(names[j]) + "_r" + std::to_string(k));
    for (std::size_t j = 0; j < 17; ++j) t.columns.push_back(std::string(names[j]) + "_conf");
    std::vector<std::array<Quat<double>, 17>> want(4);
    for (std::size_t f = 0; f < 4; ++f) {
        std::vector<double> row{static_cast<double>(f), static_cast<double>(f) / 30.0};
        for (std::size_t j = 0; j < 17; ++j) {
            want[f][j] = Quat<double>(Eigen::AngleAxis<double>(0.1 * static_cast<double>(j + f), Vec3<double>(1, 2, 3).normalized()));
            std::array<double, 3> e{};
            em::math::encode_rotation(want[f][j], em::math::RotationEncoding::expmap, std::span<double>(e));
            row.insert(row.end(), e.begin(), e.end());
        }
        for (std::size_t j = 0; j < 17; ++j) row.push_back(j == 4 && f == 2 ? 0.0 : 1.0);
        t.rows.push_back(row);
    }
    em::io::write_csv_table(t, dir / "upper.csv");
    CHECK(rt::detect_input_kind(dir / "upper.csv") == "upper_csv");
    auto src = rt::read_upper_body_csv(dir / "upper.csv");
    CHECK(src.fps() == doctest::Approx(30.0));
    REQUIRE(src.data().size() == 4);
    for (std::size_t f = 0; f < 4; ++f)
        for (std::size_t j = 0; j < 17; ++j) ENVMOTION_CHECK_QUAT_EQ(src.data()[f].rotations[j].cast<double>(), want[f][j], 1e-6);
    CHECK(src.data()[2].confidence[4] == 0.0f);
    // Errors: a missing column, a bad confidence.
    auto broken = t;
    broken.columns[5] = "Bogus_r0";
    em::io::write_csv_table(broken, dir / "broken.csv");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::read_upper_body_csv(dir / "broken.csv"), "broken.csv:1: expected a column 'SpineMid_r0'");
    auto conf = t;
    conf.rows[1].back() = 3.0;
    em::io::write_csv_table(conf, dir / "conf.csv");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::read_upper_body_csv(dir / "conf.csv"), "conf.csv:3: column 'ThumbRight_conf': expected a confidence in [0, 1], found 3");
    auto back = t;
    back.rows[2][1] = 0.0;
    em::io::write_csv_table(back, dir / "back.csv");
    ENVMOTION_CHECK_THROWS_WITH_SUBSTR(rt::read_upper_body_csv(dir / "back.csv"), "back.csv:4: column 'time': expected a time after the previous row's");
    // A dropped frame (a step of 2/30 s between rows 1 and 2): resampled onto 30 fps by time,
    // the missing frame is halfway between its neighbours.
    auto dropped = t;
    for (std::size_t f = 2; f < 4; ++f) dropped.rows[f][1] = static_cast<double>(f + 1) / 30.0;
    em::io::write_csv_table(dropped, dir / "dropped.csv");
    const auto ds = rt::load_pose_source(dir / "dropped.csv");
    REQUIRE(ds.data().size() == 5);
    CHECK(ds.fps() == doctest::Approx(30.0));
    for (std::size_t j = 0; j < 17; ++j) {
        ENVMOTION_CHECK_QUAT_EQ(ds.data()[2].rotations[j].cast<double>(), want[1][j].slerp(0.5, want[2][j]), 1e-5);
        ENVMOTION_CHECK_QUAT_EQ(ds.data()[4].rotations[j].cast<double>(), want[3][j], 1e-6);
    }
}

TEST_CASE("drive(): a whole BVH input, the summary and the motion clip agree with the per-frame poses") {
    ENVMOTION_REQUIRE_DATA(bvh, "mocap/cmu/07_01.bvh");
    auto src = rt::upper_body_from_bvh(bvh);
    const auto m = rt::DriverModel::load(default_model());
    rt::AvatarDriver d(m);
    const auto r = rt::drive(d, src, *src.root_path());
    CHECK(r.frame_count() == src.data().size());
    CHECK(r.motion.frames() == r.frame_count());
    // FK of the motion clip reproduces the stored positions (ground contact is in the root translation).
    std::vector<Vec3<float>> pos(r.positions.size());
    em::skeleton::clip_positions(r.motion, std::span(pos));
    float worst = 0.0f;
    for (std::size_t i = 0; i < pos.size(); ++i) worst = std::max(worst, (pos[i] - r.positions[i]).norm());
    CHECK(worst < 1e-5f);
    const auto s = rt::drive_summary(r, *m);
    CHECK(s["frames"] == r.frame_count());
    CHECK(s["per_frame"]["head_height_m"].size() == r.frame_count());
    CHECK(s["sensor_on_frames"] == 0);  // empty scene
}
