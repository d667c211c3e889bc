// envmotion._envmotion: pybind11 bindings of the runtime (model, driver, scene, sensor, BVH / scene / input files).
// SPDX-License-Identifier: MIT
// One translation unit (CMake target envmotion_python, docs/python.md). Arrays in and out are
// float32 numpy arrays; rotations are unit quaternions (w, x, y, z), positions metres, +Y up,
// right-handed, the avatar facing +Z at heading 0 (the library's conventions). The GIL is released
// while the driver steps; envmotion errors become Python exceptions carrying the library's message.
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/scene_json.hpp>
#include <envmotion/runtime/drive.hpp>
#include <envmotion/skeleton/clip_ops.hpp>
#include <envmotion/version.hpp>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace py = pybind11;
namespace em = envmotion;
namespace rt = envmotion::runtime;

namespace {

using F32 = py::array_t<float, py::array::c_style | py::array::forcecast>;
constexpr std::size_t UJ = rt::upper_joint_count;

/// Checks an array's shape (-1 = any) and names the argument, expected and found.
void need_shape(const py::array& a, std::initializer_list<py::ssize_t> shape, const char* what) {
    bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
    std::size_t i = 0;
    for (auto s : shape) {
        if (ok && s >= 0 && a.shape(static_cast<py::ssize_t>(i)) != s) ok = false;
        ++i;
    }
    if (ok) return;
    std::string want = "(", got = "(";
    i = 0;
    for (auto s : shape) want += (i++ ? ", " : "") + (s < 0 ? std::string("n") : std::to_string(s));
    for (py::ssize_t k = 0; k < a.ndim(); ++k) got += (k ? ", " : "") + std::to_string(a.shape(k));
    throw py::value_error(std::string(what) + ": expected an array of shape " + want + "), found " + got + ")");
}

template <class T>
py::array_t<T> make_array(std::vector<py::ssize_t> shape) {
    return py::array_t<T>(shape);
}

/// The driver's per-frame output copied into numpy arrays.
py::dict pose_dict(const rt::AvatarDriver& d) {
    const auto& p = d.pose();
    const auto J = static_cast<py::ssize_t>(p.world.size());
    auto lr = make_array<float>({J, 4}), wp = make_array<float>({J, 3});
    float* l = lr.mutable_data();
    float* w = wp.mutable_data();
    for (py::ssize_t j = 0; j < J; ++j) {
        const auto& q = p.local_rotations[static_cast<std::size_t>(j)];
        l[4 * j] = q.w(), l[4 * j + 1] = q.x(), l[4 * j + 2] = q.y(), l[4 * j + 3] = q.z();
        const auto& t = p.world[static_cast<std::size_t>(j)].translation;
        w[3 * j] = t.x(), w[3 * j + 1] = t.y(), w[3 * j + 2] = t.z();
    }
    py::dict r;
    r["local_rotations"] = lr;
    r["world_positions"] = wp;
    r["flags"] = p.flags;
    r["held_inputs"] = p.held_inputs;
    r["head_height"] = p.head_height;
    r["crouched"] = p.crouched;
    r["network_root_height"] = p.network_root_height;
    r["ground_offset"] = p.ground_offset;
    r["contacts"] = py::array_t<float>(2, p.contact.data());
    r["sensor"] = py::array_t<float>(static_cast<py::ssize_t>(p.sensor.size()), p.sensor.data());
    r["foot_lock_weight"] = py::array_t<float>(2, p.foot_lock_weight.data());
    r["clearance_drop"] = p.clearance_drop;
    return r;
}

/// Upper-body frame from (17, 4) wxyz rotations and (17,) confidences (or none = all 1).
void fill_frame(rt::UpperBodyFrame& f, const float* q, const float* conf) noexcept {
    for (std::size_t j = 0; j < UJ; ++j) {
        f.rotations[j] = em::math::Quat<float>(q[4 * j], q[4 * j + 1], q[4 * j + 2], q[4 * j + 3]);
        f.confidence[j] = conf ? conf[j] : 1.0f;
    }
}

/// RootMotion from (x, z, heading) plus the optional velocity (vx, vz), turn rate and the
/// look-ahead points (3 x (x, z)); NaN entries mean "absent" (the driver derives them).
rt::RootMotion root_motion(const float* r, const float* vel, const float* turn, const float* ahead) noexcept {
    rt::RootMotion m;
    m.position = em::math::Vec3<float>(r[0], 0.0f, r[1]);
    m.heading = r[2];
    if (vel && std::isfinite(vel[0]) && std::isfinite(vel[1])) m.velocity = em::math::Vec3<float>(vel[0], 0.0f, vel[1]);
    if (turn && std::isfinite(*turn)) m.turn_rate = *turn;
    if (ahead && std::isfinite(ahead[0])) {
        std::array<em::math::Vec3<float>, 3> a;
        for (std::size_t i = 0; i < 3; ++i) a[i] = em::math::Vec3<float>(ahead[2 * i], 0.0f, ahead[2 * i + 1]);
        m.ahead = a;
    }
    return m;
}

struct Model {
    std::shared_ptr<const rt::DriverModel> m;
};

struct Scene {
    std::shared_ptr<const rt::SceneIndex> index;
    std::vector<std::string> names;
};

Scene scene_from_boxes(const F32& mins, const F32& maxs, double floor, std::vector<std::string> names) {
    need_shape(mins, {-1, 3}, "min");
    need_shape(maxs, {mins.shape(0), 3}, "max");
    std::vector<em::math::Aabb<float>> boxes;
    const float* a = mins.data();
    const float* b = maxs.data();
    for (py::ssize_t i = 0; i < mins.shape(0); ++i)
        boxes.push_back(em::math::Aabb<float>::from_min_max(em::math::Vec3<float>(a[3 * i], a[3 * i + 1], a[3 * i + 2]),
                                                           em::math::Vec3<float>(b[3 * i], b[3 * i + 1], b[3 * i + 2])));
    if (!names.empty() && names.size() != boxes.size())
        throw py::value_error("names: expected " + std::to_string(boxes.size()) + " box names, found " + std::to_string(names.size()));
    return Scene{std::make_shared<const rt::SceneIndex>(std::move(boxes), floor), std::move(names)};
}

class Driver {
public:
    explicit Driver(const Model& m) : d_(m.m) {}

    rt::AvatarDriver& get() noexcept { return d_; }
    const rt::AvatarDriver& get() const noexcept { return d_; }
    void set_scene(const Scene& s) { d_.set_scene(s.index); }

    py::dict step(const F32& rot, const std::optional<F32>& conf, const F32& root, const std::optional<F32>& vel,
                  std::optional<float> turn, const std::optional<F32>& ahead) {
        need_shape(rot, {UJ, 4}, "rotations");
        if (conf) need_shape(*conf, {UJ}, "confidence");
        need_shape(root, {3}, "root");
        if (vel) need_shape(*vel, {2}, "velocity");
        if (ahead) need_shape(*ahead, {3, 2}, "ahead");
        fill_frame(frame_, rot.data(), conf ? conf->data() : nullptr);
        const float t = turn ? *turn : NAN;
        const auto rm = root_motion(root.data(), vel ? vel->data() : nullptr, turn ? &t : nullptr, ahead ? ahead->data() : nullptr);
        {
            py::gil_scoped_release nogil;
            d_.step(frame_, rm);
        }
        return pose_dict(d_);
    }

    py::dict run(const F32& rot, const std::optional<F32>& conf, const F32& root, const std::optional<F32>& vel,
                 const std::optional<F32>& turn, const std::optional<F32>& ahead, bool reset) {
        need_shape(rot, {-1, UJ, 4}, "rotations");
        const py::ssize_t N = rot.shape(0);
        if (conf) need_shape(*conf, {N, UJ}, "confidence");
        need_shape(root, {N, 3}, "root");
        if (vel) need_shape(*vel, {N, 2}, "velocity");
        if (turn) need_shape(*turn, {N}, "turn_rate");
        if (ahead) need_shape(*ahead, {N, 3, 2}, "ahead");
        const auto& m = d_.model();
        const auto J = static_cast<py::ssize_t>(m.joints()), Out = static_cast<py::ssize_t>(m.output_size());
        constexpr auto C = static_cast<py::ssize_t>(rt::Sensor::cell_count);
        auto lr = make_array<float>({N, J, 4}), wp = make_array<float>({N, J, 3}), out = make_array<float>({N, Out}),
             sen = make_array<float>({N, C}), con = make_array<float>({N, 2}), head = make_array<float>({N});
        auto flags = make_array<std::uint32_t>({N});
        const float* q = rot.data();
        const float* c = conf ? conf->data() : nullptr;
        const float* r = root.data();
        const float* v = vel ? vel->data() : nullptr;
        const float* tr = turn ? turn->data() : nullptr;
        const float* ah = ahead ? ahead->data() : nullptr;
        float *plr = lr.mutable_data(), *pwp = wp.mutable_data(), *pout = out.mutable_data(), *psen = sen.mutable_data(),
              *pcon = con.mutable_data(), *phead = head.mutable_data();
        std::uint32_t* pfl = flags.mutable_data();
        {
            py::gil_scoped_release nogil;
            if (reset) d_.reset();
            for (py::ssize_t f = 0; f < N; ++f) {
                fill_frame(frame_, q + f * UJ * 4, c ? c + f * UJ : nullptr);
                const auto& p = d_.step(frame_, root_motion(r + 3 * f, v ? v + 2 * f : nullptr, tr ? tr + f : nullptr, ah ? ah + 6 * f : nullptr));
                for (py::ssize_t j = 0; j < J; ++j) {
                    const auto& lq = p.local_rotations[static_cast<std::size_t>(j)];
                    float* o = plr + (f * J + j) * 4;
                    o[0] = lq.w(), o[1] = lq.x(), o[2] = lq.y(), o[3] = lq.z();
                    const auto& t = p.world[static_cast<std::size_t>(j)].translation;
                    float* w = pwp + (f * J + j) * 3;
                    w[0] = t.x(), w[1] = t.y(), w[2] = t.z();
                }
                const auto y = d_.output();
                std::copy(y.begin(), y.end(), pout + f * Out);
                std::copy(p.sensor.begin(), p.sensor.end(), psen + f * C);
                pcon[2 * f] = p.contact[0], pcon[2 * f + 1] = p.contact[1];
                phead[f] = p.head_height;
                pfl[f] = p.flags;
            }
        }
        py::dict res;
        res["local_rotations"] = lr;
        res["world_positions"] = wp;
        res["network_outputs"] = out;
        res["sensor"] = sen;
        res["contacts"] = con;
        res["head_height"] = head;
        res["flags"] = flags;
        return res;
    }

    py::array_t<float> query_sensor(float x, float z, float heading, const std::optional<Scene>& scene) const {
        const auto& m = d_.model();
        rt::Sensor grid(m.sensor_layout);
        const auto& idx = scene ? *scene->index : *d_.scene();
        grid.place(em::sensor::Placement<float>::from_heading(em::math::Vec3<float>(x, idx.floor_height(), z), heading));
        std::array<float, rt::Sensor::cell_count> out{};
        grid.update(idx.bvh(), std::span<float, rt::Sensor::cell_count>(out), m.sensor_mode);
        return py::array_t<float>(static_cast<py::ssize_t>(out.size()), out.data());
    }

private:
    rt::AvatarDriver d_;
    rt::UpperBodyFrame frame_;
};

py::dict clip_dict(const em::skeleton::Clip<double>& c) {
    const auto& s = c.skeleton();
    const auto J = static_cast<py::ssize_t>(s.size()), F = static_cast<py::ssize_t>(c.frames());
    std::vector<std::string> names;
    std::vector<int> parents;
    auto off = make_array<double>({J, 3});
    for (py::ssize_t j = 0; j < J; ++j) {
        names.push_back(s.name(static_cast<std::size_t>(j)));
        parents.push_back(s.parent(static_cast<std::size_t>(j)));
        const auto o = s.offset(static_cast<std::size_t>(j));
        for (int k = 0; k < 3; ++k) off.mutable_data()[3 * j + k] = o[k];
    }
    auto rot = make_array<double>({F, J, 4}), root = make_array<double>({F, 3});
    for (py::ssize_t f = 0; f < F; ++f) {
        const auto r = c.rotations(static_cast<std::size_t>(f));
        for (py::ssize_t j = 0; j < J; ++j) {
            const auto& q = r[static_cast<std::size_t>(j)];
            double* o = rot.mutable_data() + (f * J + j) * 4;
            o[0] = q.w(), o[1] = q.x(), o[2] = q.y(), o[3] = q.z();
        }
        const auto p = c.root_position(static_cast<std::size_t>(f));
        for (int k = 0; k < 3; ++k) root.mutable_data()[3 * f + k] = p[k];
    }
    py::dict d;
    d["joint_names"] = names;
    d["parents"] = parents;
    d["offsets"] = off;
    d["frame_time"] = c.frame_time();
    d["rotations"] = rot;
    d["root_positions"] = root;
    return d;
}

}  // namespace

PYBIND11_MODULE(_envmotion, m) {
    m.doc() = "envmotion runtime bindings (pybind11): Model, Driver, Scene, input and scene files";
    m.attr("version") = ENVMOTION_VERSION_STRING;
    // The library's exceptions, most general first (pybind11 tries the last registered first).
    static py::exception<em::error> base(m, "Error", PyExc_RuntimeError);
    py::register_exception<em::parse_error>(m, "ParseError", PyExc_ValueError);
    py::register_exception<em::io_error>(m, "IoError", PyExc_OSError);
    py::register_exception<em::dimension_error>(m, "DimensionError", PyExc_ValueError);
    py::register_exception<em::invalid_argument>(m, "InvalidArgument", PyExc_ValueError);
    m.attr("upper_joint_names") = [] {
        std::vector<std::string> v;
        for (std::size_t j = 0; j < UJ; ++j) v.emplace_back(em::skeleton::joint_sets::kinect_v2_upper.names[j]);
        return v;
    }();

    py::class_<Model>(m, "Model", "A model file loaded for driving (shared, immutable; one per .emw).")
        .def_static(
            "load", [](const std::string& path, bool reference) {
                return Model{rt::DriverModel::load(path, reference ? rt::NetworkKernel::reference : rt::NetworkKernel::automatic)};
            },
            py::arg("path"), py::arg("reference_kernel") = false, "Loads and checks an .emw (self-test included).")
        .def_property_readonly("name", [](const Model& x) { return x.m->name; })
        .def_property_readonly("input_size", [](const Model& x) { return x.m->input_size(); })
        .def_property_readonly("output_size", [](const Model& x) { return x.m->output_size(); })
        .def_property_readonly("joint_count", [](const Model& x) { return x.m->joints(); })
        .def_property_readonly("joint_names", [](const Model& x) {
            std::vector<std::string> v;
            for (std::size_t j = 0; j < x.m->joints(); ++j) v.push_back(x.m->skeleton->name(j));
            return v;
        })
        .def_property_readonly("parents", [](const Model& x) {
            std::vector<int> v;
            for (std::size_t j = 0; j < x.m->joints(); ++j) v.push_back(x.m->skeleton->parent(j));
            return v;
        })
        .def_property_readonly("fps", [](const Model& x) { return x.m->fps; })
        .def_property_readonly("encoding", [](const Model& x) { return std::string(em::math::to_string(x.m->encoding)); })
        .def_property_readonly("with_sensor", [](const Model& x) { return x.m->with_sensor; })
        .def_property_readonly("locomotion_inputs", [](const Model& x) { return x.m->locomotion_inputs; })
        .def_property_readonly("has_contacts", [](const Model& x) { return x.m->has_contacts; })
        .def_property_readonly("standing_head_height", [](const Model& x) { return x.m->standing_head_height; })
        .def_property_readonly("kernel", [](const Model& x) { return x.m->network->kernel(); })
        .def_property_readonly(
            "smoothing",
            [](const Model& x) -> py::object {
                // The output filter the file declares (metadata extra.smoothing) as drivers run it, or
                // None; the same fields and values as `envmotion nn smoothing` prints.
                if (!x.m->smoothing) return py::none();
                return py::module_::import("json").attr("loads")(rt::detail::smoothing_to_json(*x.m->smoothing).dump());
            },
            "The output filter the model file declares (metadata extra.smoothing) and its drivers run: "
            "{'rotations': {...}, 'root_height': {...}}, or None (the library's defaults).")
        .def_property_readonly(
            "foot_lock",
            [](const Model& x) -> py::object {
                // The foot-lock fields the file declares (metadata extra.foot_lock), or None; the
                // same fields and values as `envmotion nn foot-lock` prints as `declared`.
                if (!x.m->foot_lock) return py::none();
                return py::module_::import("json").attr("loads")(rt::detail::foot_lock_to_json(*x.m->foot_lock).dump());
            },
            "The foot-lock settings the model file declares (metadata extra.foot_lock) and its drivers run in place of "
            "the library's: e.g. {'blend_out_frames': 3}, or None.");

    py::class_<Scene>(m, "Scene", "Axis-aligned boxes (metres, world frame) and a floor height, indexed for the sensor.")
        .def(py::init(&scene_from_boxes), py::arg("min"), py::arg("max"), py::arg("floor") = 0.0,
             py::arg("names") = std::vector<std::string>{}, "Boxes from (n, 3) min and max corners.")
        .def_static(
            "load", [](const std::string& path) {
                const auto s = em::io::read_scene_json<double>(path);
                std::vector<std::string> names;
                for (std::size_t i = 0; i < s.size(); ++i) names.push_back(s.name(i));
                return Scene{std::make_shared<const rt::SceneIndex>(s), names};
            },
            py::arg("path"), "Reads an envmotion scene JSON file ({\"boxes\": [{\"name\", \"min\", \"max\"}], ...}).")
        .def_property_readonly("names", [](const Scene& s) { return s.names; })
        .def_property_readonly("floor", [](const Scene& s) { return s.index->floor_height(); })
        .def_property_readonly("min", [](const Scene& s) {
            auto a = make_array<float>({static_cast<py::ssize_t>(s.index->boxes().size()), 3});
            for (std::size_t i = 0; i < s.index->boxes().size(); ++i)
                for (int k = 0; k < 3; ++k) a.mutable_data()[3 * i + static_cast<std::size_t>(k)] = s.index->boxes()[i].min[k];
            return a;
        })
        .def_property_readonly("max", [](const Scene& s) {
            auto a = make_array<float>({static_cast<py::ssize_t>(s.index->boxes().size()), 3});
            for (std::size_t i = 0; i < s.index->boxes().size(); ++i)
                for (int k = 0; k < 3; ++k) a.mutable_data()[3 * i + static_cast<std::size_t>(k)] = s.index->boxes()[i].max[k];
            return a;
        })
        .def("__len__", [](const Scene& s) { return s.index->boxes().size(); });

    py::class_<Driver>(m, "Driver", "Drives one avatar with a Model (not thread-safe; one per avatar or thread).")
        .def(py::init([](const Model& model, bool smoothing, bool foot_lock, bool clearance, const std::string& ground) {
                 auto d = std::make_unique<Driver>(model);
                 rt::DriverOptions o = d->get().options();
                 o.smoothing.enabled = smoothing;
                 o.foot_lock.enabled = foot_lock;
                 o.clearance.enabled = clearance;
                 if (ground == "none") o.ground = rt::GroundContact::none;
                 else if (ground != "clamp") throw py::value_error("ground: expected 'clamp' or 'none', found '" + ground + "'");
                 d->get().set_options(o);
                 return d;
             }),
             py::arg("model"), py::arg("smoothing") = true, py::arg("foot_lock") = true, py::arg("clearance") = true,
             py::arg("ground") = "clamp")
        .def_property_readonly("model", [](const Driver& d) { return Model{d.get().model_ptr()}; })
        .def("set_scene", &Driver::set_scene, py::arg("scene"))
        .def(
            "set_scene_boxes", [](Driver& d, const F32& mins, const F32& maxs, double floor) { d.set_scene(scene_from_boxes(mins, maxs, floor, {})); },
            py::arg("min"), py::arg("max"), py::arg("floor") = 0.0, "Replaces the scene by (n, 3) min / max boxes (metres).")
        .def(
            "force_sensor", [](Driver& d, std::optional<float> v) { d.get().force_sensor(v); }, py::arg("value"),
            "Every sensor cell forced to value (e.g. 0: the counterfactual), or back to the scene with None.")
        .def("reset", [](Driver& d) { d.get().reset(); }, "Start of a new sequence (network state, held values, filters).")
        .def("step", &Driver::step, py::arg("rotations"), py::arg("confidence") = py::none(), py::arg("root"),
             py::arg("velocity") = py::none(), py::arg("turn_rate") = py::none(), py::arg("ahead") = py::none(),
             "One frame: rotations (17, 4) wxyz upper-body (envmotion.upper_joint_names order), confidence (17,),\n"
             "root (x, z, heading) [+ velocity (vx, vz), turn_rate, ahead (3, 2)]. Returns a dict of numpy arrays\n"
             "(local_rotations (J, 4), world_positions (J, 3), sensor, contacts) and the frame's flags / heights.")
        .def("run", &Driver::run, py::arg("rotations"), py::arg("confidence") = py::none(), py::arg("root"),
             py::arg("velocity") = py::none(), py::arg("turn_rate") = py::none(), py::arg("ahead") = py::none(),
             py::arg("reset") = true,
             "A whole sequence (N frames, arrays with a leading N): world_positions (N, J, 3), local_rotations (N, J, 4),\n"
             "network_outputs (N, Out) de-normalised, sensor (N, 50), contacts (N, 2), head_height (N,), flags (N,).\n"
             "The GIL is released for the whole loop.")
        .def_property_readonly("network_input", [](const Driver& d) {
            const auto x = d.get().network_input();
            return py::array_t<float>(static_cast<py::ssize_t>(x.size()), x.data());
        })
        .def_property_readonly("network_output", [](const Driver& d) {
            const auto y = d.get().output();
            return py::array_t<float>(static_cast<py::ssize_t>(y.size()), y.data());
        })
        .def("pose", [](const Driver& d) { return pose_dict(d.get()); }, "The last frame's output (as step returns).")
        .def("query_sensor", &Driver::query_sensor, py::arg("x"), py::arg("z"), py::arg("heading"), py::arg("scene") = py::none(),
             "The 50 sensor values at floor point (x, z) and heading in the driver's scene (or `scene`), without stepping.");

    m.def(
        "read_bvh", [](const std::string& path, double scale) { auto c = em::io::read_bvh<double>(path); return clip_dict(scale == 1.0 ? c : em::skeleton::scaled(c, scale)); },
        py::arg("path"), py::arg("scale") = 1.0,
        "A BVH clip: joint_names, parents, offsets (J, 3), frame_time, rotations (F, J, 4) local wxyz, root_positions (F, 3) (units x scale).");
    m.def(
        "load_input",
        [](const std::string& path, double fps, double scale, std::uint64_t seed, const std::optional<std::string>& path_spec,
           std::optional<std::size_t> max_frames) {
            rt::BvhInputOptions o;
            o.fps = fps;
            o.scale = scale;
            o.op.seed = seed;
            auto src = rt::load_pose_source(path, o);
            const rt::RootPath rp = path_spec ? rt::parse_path_spec(*path_spec)
                                              : (src.root_path() ? *src.root_path() : rt::RootPath::straight(1.0));
            std::vector<rt::UpperBodyFrame> frames;
            rt::UpperBodyFrame f;
            while (frames.size() < max_frames.value_or(static_cast<std::size_t>(-1)) && src.next(f)) frames.push_back(f);
            const auto N = static_cast<py::ssize_t>(frames.size());
            auto rot = make_array<float>({N, UJ, 4}), conf = make_array<float>({N, UJ}), root = make_array<float>({N, 3}),
                 ahead = make_array<float>({N, 3, 2});
            for (py::ssize_t i = 0; i < N; ++i) {
                for (std::size_t j = 0; j < UJ; ++j) {
                    const auto& q = frames[static_cast<std::size_t>(i)].rotations[j];
                    float* o4 = rot.mutable_data() + (i * static_cast<py::ssize_t>(UJ) + static_cast<py::ssize_t>(j)) * 4;
                    o4[0] = q.w(), o4[1] = q.x(), o4[2] = q.y(), o4[3] = q.z();
                    conf.mutable_data()[i * static_cast<py::ssize_t>(UJ) + static_cast<py::ssize_t>(j)] = frames[static_cast<std::size_t>(i)].confidence[j];
                }
                const auto rm = rp.at_with_lookahead(static_cast<double>(i) / src.fps());
                float* r3 = root.mutable_data() + 3 * i;
                r3[0] = rm.position.x(), r3[1] = rm.position.z(), r3[2] = rm.heading;
                for (std::size_t k = 0; k < 3; ++k) {
                    ahead.mutable_data()[6 * i + 2 * static_cast<py::ssize_t>(k)] = (*rm.ahead)[k].x();
                    ahead.mutable_data()[6 * i + 2 * static_cast<py::ssize_t>(k) + 1] = (*rm.ahead)[k].z();
                }
            }
            py::dict d;
            d["rotations"] = rot;
            d["confidence"] = conf;
            d["root"] = root;
            d["ahead"] = ahead;
            d["fps"] = src.fps();
            d["description"] = src.describe();
            return d;
        },
        py::arg("path"), py::arg("fps") = 30.0, py::arg("scale") = 0.056444, py::arg("seed") = 1, py::arg("path_spec") = py::none(),
        py::arg("max_frames") = py::none(),
        "The input `envmotion drive --input` reads (a BVH through the virtual seated operator, an upper-body CSV, a Kinect CSV\n"
        "or NTU file) at fps, with the root path (the clip's own, or path_spec as --path) sampled per frame: rotations\n"
        "(N, 17, 4), confidence (N, 17), root (N, 3) = (x, z, heading), ahead (N, 3, 2) = the path 0.25 / 0.5 / 1 s ahead.");
}
