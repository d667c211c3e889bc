# The pybind11 module (CMake target envmotion_python, PYTHONPATH=<build>/python): stepping from Python == `envmotion drive`.
# SPDX-License-Identifier: MIT
import csv
import os
import threading

import numpy as np
import pytest

from conftest import SOURCE, in_ci, run

import envmotion

if not getattr(envmotion, "has_runtime", False):
    msg = "the compiled module envmotion._envmotion is not importable (%s): build the CMake target envmotion_python and " \
          "put <build>/python first on PYTHONPATH" % getattr(envmotion, "runtime_import_error", "?")
    if in_ci():
        raise RuntimeError("CI=true: " + msg)
    pytest.skip(msg, allow_module_level=True)

MODEL = os.path.join(SOURCE, "examples", "models", "fast.emw")
SCENE = os.path.join(SOURCE, "examples", "scenes", "corridor.json")
FRAMES = 90


def test_one_import_finds_the_package_and_the_module():
    from envmotion import data, emw  # noqa: F401  (the pure-Python parts, copied next to the module)
    assert envmotion.Driver and envmotion.Model and len(envmotion.upper_joint_names) == 17
    assert os.path.dirname(envmotion.__file__) == os.path.dirname(envmotion._envmotion.__file__)


def drive_csv(path):
    rows = list(csv.reader(open(path)))
    head, vals = rows[0], rows[1:]
    qcols = [i for i, h in enumerate(head) if h.endswith(("_qw", "_qx", "_qy", "_qz"))]
    pcols = [i for i, h in enumerate(head) if h.endswith(("_x", "_y", "_z"))]
    # to_chars writes the shortest text that reads back as the same double, here an exact float.
    q = np.array([[float(r[i]) for i in qcols] for r in vals]).astype(np.float32)
    p = np.array([[float(r[i]) for i in pcols] for r in vals]).astype(np.float32)
    return q.reshape(len(vals), -1, 4), p.reshape(len(vals), -1, 3)


@pytest.fixture(scope="module")
def drive_run(tmp_path_factory, cli, data_dir):
    out = tmp_path_factory.mktemp("drive")
    bvh = os.path.join(data_dir, "mocap", "cmu", "05_01.bvh")
    run([cli, "drive", "--model", MODEL, "--input", bvh, "--scene", SCENE, "--frames", str(FRAMES), "--out", str(out)])
    return bvh, drive_csv(out / "motion.csv")


def test_a_sequence_from_python_equals_the_cpp_driver_bit_for_bit(drive_run):
    bvh, (q_cpp, p_cpp) = drive_run
    m = envmotion.Model.load(MODEL)
    assert m.input_size == 113 and m.output_size == 96 and m.has_contacts and len(m.locomotion_inputs) == 12
    d = envmotion.Driver(m)
    d.set_scene(envmotion.Scene.load(SCENE))
    inp = envmotion.load_input(bvh, fps=m.fps, max_frames=FRAMES)
    r = d.run(inp["rotations"], inp["confidence"], inp["root"], ahead=inp["ahead"])
    assert r["world_positions"].shape == (FRAMES, m.joint_count, 3) and r["world_positions"].dtype == np.float32
    assert np.array_equal(r["world_positions"], p_cpp)
    assert np.array_equal(r["local_rotations"], q_cpp)
    assert (r["flags"] & 8).any()  # the corridor's ceiling reaches the sensor (bit sensor_on)
    # Frame by frame through step() the same, and query_sensor sees what the step's sensor saw.
    d2 = envmotion.Driver(m)
    d2.set_scene_boxes(envmotion.Scene.load(SCENE).min, envmotion.Scene.load(SCENE).max)
    for f in range(FRAMES):
        p = d2.step(inp["rotations"][f], inp["confidence"][f], inp["root"][f], ahead=inp["ahead"][f])
        assert np.array_equal(p["world_positions"], r["world_positions"][f]), f
        assert np.array_equal(d2.network_output, r["network_outputs"][f])
        x, z, h = inp["root"][f]
        assert np.array_equal(d2.query_sensor(float(x), float(z), float(h)), p["sensor"])


def test_the_gil_is_released_and_drivers_are_independent(drive_run):
    bvh, (_, p_cpp) = drive_run
    m = envmotion.Model.load(MODEL)
    inp = envmotion.load_input(bvh, fps=m.fps, max_frames=FRAMES)
    scene = envmotion.Scene.load(SCENE)
    results = [None] * 4

    def work(i):
        d = envmotion.Driver(m)
        d.set_scene(scene)
        results[i] = d.run(inp["rotations"], inp["confidence"], inp["root"], ahead=inp["ahead"])["world_positions"]
    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        assert np.array_equal(r, p_cpp)


def test_errors_carry_the_librarys_messages(tmp_path):
    with pytest.raises(envmotion.IoError, match="nope.emw"):
        envmotion.Model.load(str(tmp_path / "nope.emw"))
    bad = tmp_path / "bad.emw"
    bad.write_bytes(b"PK\x03\x04xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx")
    with pytest.raises(envmotion.ParseError, match="magic at offset 0 should be 'EMWMODEL'"):
        envmotion.Model.load(str(bad))
    assert issubclass(envmotion.ParseError, ValueError) and issubclass(envmotion.IoError, OSError)
    d = envmotion.Driver(envmotion.Model.load(MODEL))
    with pytest.raises(ValueError, match=r"rotations: expected an array of shape \(17, 4\), found \(16, 4\)"):
        d.step(np.zeros((16, 4), np.float32), None, np.zeros(3, np.float32))
    with pytest.raises(envmotion.InvalidArgument, match="box 0: expected finite corners with min < max"):
        d.set_scene_boxes(np.array([[0, 2, 0]], np.float32), np.array([[1, 1, 1]], np.float32))
    with pytest.raises(envmotion.ParseError):
        (tmp_path / "s.json").write_text('{"boxes": [{"name": "a", "min": [0, 0], "max": [1, 1, 1]}]}')
        envmotion.Scene.load(str(tmp_path / "s.json"))


def test_read_bvh(data_dir):
    c = envmotion.read_bvh(os.path.join(data_dir, "mocap", "cmu", "05_01.bvh"), scale=0.056444)
    assert len(c["joint_names"]) == 31 and c["parents"][0] == -1 and c["rotations"].shape[1:] == (31, 4)
    assert c["frame_time"] == pytest.approx(1 / 120, rel=1e-5)  # the file says 0.0083333
    assert np.allclose(np.linalg.norm(c["rotations"], axis=-1), 1.0, atol=1e-9)


def test_the_declared_output_filter():
    """fast.emw declares its rotation filter (metadata extra.smoothing); nosensor.emw declares none."""
    s = envmotion.Model.load(MODEL).smoothing
    assert s is not None and s["rotations"]["lag_compensation"] == pytest.approx(0.4)
    assert s["rotations"]["min_cutoff"] == pytest.approx(10.0) and s["root_height"]["min_cutoff"] == pytest.approx(3.0)
    assert envmotion.Model.load(os.path.join(SOURCE, "examples", "models", "nosensor.emw")).smoothing is None


def test_the_declared_foot_lock_settings(tmp_path):
    """A file declaring foot-lock fields (metadata extra.foot_lock) shows exactly those; a bad one is a load error naming it."""
    from envmotion import emw
    sd, meta, _, dtype = emw.read_model(os.path.join(SOURCE, "examples", "models", "nosensor.emw"))
    assert envmotion.Model.load(os.path.join(SOURCE, "examples", "models", "nosensor.emw")).foot_lock is None
    meta["foot_lock"] = {"blend_out_frames": 3, "heel_off": False}
    emw.write_model(str(tmp_path / "m.emw"), sd, dtype=dtype, metadata=meta)
    assert envmotion.Model.load(str(tmp_path / "m.emw")).foot_lock == {"blend_out_frames": 3, "heel_off": False}
    meta["foot_lock"] = {"blend_out_frames": 3.5}
    emw.write_model(str(tmp_path / "bad.emw"), sd, dtype=dtype, metadata=meta)
    with pytest.raises(Exception, match=r"bad\.emw: metadata field 'extra\.foot_lock\.blend_out_frames': expected an integer"):
        envmotion.Model.load(str(tmp_path / "bad.emw"))
