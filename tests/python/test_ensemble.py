# envmotion.ensemble: K models as one LSTM whose output is their mean, checked by PyTorch and by the C++ runtime.
# SPDX-License-Identifier: MIT
import json
import os
import subprocess

import numpy as np
import pytest

from conftest import python_env, run
from envmotion import emw
from envmotion.ensemble import ensemble_files, ensemble_state_dict
from envmotion.rng import random_lstm_dense

META = {"normalisation": {"input_mean": [0.0] * 5, "input_std": [1.0] * 5, "output_mean": [0.5] * 4, "output_std": [2.0] * 4},
        "rotation_encoding": "expmap"}


def members(k, seed=3):
    return [emw.numpy_state_dict(random_lstm_dense(5, 3, 4, seed + i)) for i in range(k)]


def write(path, sd, dtype="f32", meta=None):
    x = np.random.default_rng(1).normal(size=(6, 5)).astype(np.float32)
    emw.write_model(str(path), sd, dtype=dtype, metadata=meta or META, self_test_inputs=x)
    return str(path)


def test_the_merged_lstm_outputs_the_mean_of_its_members(torch):
    sds = members(3)
    merged = ensemble_state_dict(sds)
    assert emw.dims_of(merged) == (5, 9, 4)
    # Block-diagonal recurrence: member 1's units do not read member 0's.
    assert np.all(merged["lstm.weight_hh_l0"][3:6, 0:3] == 0)
    x = np.random.default_rng(7).normal(size=(40, 5)).astype(np.float32)
    want = np.mean([emw.run_torch(sd, x) for sd in sds], axis=0)
    got = emw.run_torch(merged, x)
    assert np.max(np.abs(got - want)) < 1e-5
    # ... and not the output of any one member (the test would pass on a copy otherwise).
    assert np.max(np.abs(got - emw.run_torch(sds[0], x))) > 1e-3


def test_files_bf16_when_exact_and_the_cpp_runtime_agrees(tmp_path, cli, torch):
    paths = [write(tmp_path / ("m%d.emw" % i), sd, "bf16") for i, sd in enumerate(members(2))]
    out = tmp_path / "e.emw"
    n, dtype, hidden = ensemble_files(str(out), paths)
    assert (dtype, hidden) == ("bf16", 6) and n == os.path.getsize(out)
    sd, meta, st, stored = emw.read_model(str(out))
    assert stored == "bf16" and meta["training"]["ensemble"] == 2
    assert [m["file"] for m in meta["training"]["members"]] == ["m0.emw", "m1.emw"]
    # Members stored as bf16, the 1/2 scaling exact: the merged file holds the members' values.
    m0 = emw.read_model(paths[0])[0]
    assert np.array_equal(sd["linear.weight"][:, :3], m0["linear.weight"] / 2)
    # The self-test block (PyTorch's outputs of the merged weights) against the C++ runtime.
    r = run([cli, "nn", "verify", "--model", str(out)])
    assert "PASS" in r.stdout and "FAIL" not in r.stdout
    # Three members: f32 (1/3 is not exact in bf16).
    paths.append(write(tmp_path / "m2.emw", members(3)[2], "bf16"))
    assert ensemble_files(str(tmp_path / "e3.emw"), paths)[1:] == ("f32", 9)


def test_members_must_share_shape_and_normalisation(tmp_path, torch):
    a = write(tmp_path / "a.emw", members(1)[0])
    other = json.loads(json.dumps(META))
    other["normalisation"]["output_std"][2] = 3.0
    b = write(tmp_path / "b.emw", members(1, seed=9)[0], meta=other)
    with pytest.raises(emw.ModelFileError, match=r"b\.emw: metadata normalisation\.output_std differs"):
        ensemble_files(str(tmp_path / "e.emw"), [a, b])
    c = write(tmp_path / "c.emw", emw.numpy_state_dict(random_lstm_dense(5, 4, 4, 1)))
    with pytest.raises(emw.ModelFileError, match=r"member 1 is \[5, 4, 4\]"):
        ensemble_files(str(tmp_path / "e.emw"), [a, c])
    # A member's declared output filter and foot-lock settings may differ from the others'; the
    # ensemble declares neither.
    tuned = json.loads(json.dumps(META))
    tuned["smoothing"] = {"rotations": {"lag_compensation": 0.4}}
    tuned["foot_lock"] = {"blend_out_frames": 3}
    d = write(tmp_path / "d.emw", members(1, seed=9)[0], meta=tuned)
    ensemble_files(str(tmp_path / "e.emw"), [d, a])
    merged_meta = emw.read_model(str(tmp_path / "e.emw"))[1]
    assert "smoothing" not in merged_meta and "foot_lock" not in merged_meta


def test_the_command_line(tmp_path, torch):
    paths = [write(tmp_path / ("m%d.emw" % i), sd) for i, sd in enumerate(members(2))]
    r = run(["/usr/bin/python3", "-m", "envmotion.ensemble", "--out", str(tmp_path / "e.emw")] + paths, env=python_env())
    assert "2 members -> LSTM 6, f32" in r.stdout
    bad = subprocess.run(["/usr/bin/python3", "-m", "envmotion.ensemble", "--out", str(tmp_path / "x.emw"),
                          str(tmp_path / "missing.emw")], capture_output=True, text=True, env=python_env())
    assert bad.returncode != 0 and "missing.emw" in bad.stderr


def test_the_shipped_default_is_four_members_of_the_speed_copy_recipe():
    """examples/models/default.emw = ensemble(seeds 1-4 of fast.emw's recipe trained on the build with
    speed copies, --time-warp 0.75,0.87,1.15,1.3, the ceiling-drop inputs with per-slab crouch targets
    4 cm deep, --ceiling-drop --crouch-margin 0.04, and the position term, --position-weight 100
    --position-velocity-weight 3000), declaring its foot-lock settings (examples/models/README.md)."""
    from conftest import SOURCE
    models = os.path.join(SOURCE, "examples", "models")
    sd, meta, _, dtype = emw.read_model(os.path.join(models, "default.emw"))
    _, fast_meta, _, _ = emw.read_model(os.path.join(models, "fast.emw"))
    assert dtype == "bf16" and meta["training"]["ensemble"] == 4
    members = meta["training"]["members"]
    assert [m["file"] for m in members] == ["default_seed%d.emw" % k for k in (1, 2, 3, 4)]
    assert [m["training"]["seed"] for m in members] == [1, 2, 3, 4]
    for m in members:
        t = m["training"]
        assert (t["hidden"], t["epochs"], t["batch"], t["window"], t["lr"], t["velocity_weight"], t["packing"]) == \
            (256, 30, 16, 30, 0.003, 8.0, "even")
        # The position term on the legs (stop 36), weight 100, and its cross-frame part (stop 37), 3000.
        assert t["position_weight"] == 100.0
        assert t["position_velocity_weight"] == 3000.0
        # Each member holds its last epoch (`--keep-last`, stop 41), and says so.
        assert (t["exported"], t["exported_epoch"]) == ("last_epoch", t["epochs"] - 1)
        assert t["position_joints"] == ["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
                                        "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"]
        # The speed copies: each take once more per factor, 1/f as long -> 1 + sum(1/f) = 5.12 x fast.emw's frames.
        assert t["train_frames"] == members[0]["training"]["train_frames"]
        ratio = t["train_frames"] / fast_meta["training"]["train_frames"]
        assert abs(ratio - (1 + 1 / 0.75 + 1 / 0.87 + 1 / 1.15 + 1 / 1.3)) < 0.05, ratio
    # Its own foot-lock settings (blend-out 3 frames in joint space, swing clearance 2 cm, stance drift 25 cm
    # and turn 0.8 rad, stance follow 0.1 m/s beyond 1.5 cm (3 cm until stop 41), heel-off follow up to 0.999 x leg length and at
    # most 0.8 rad, the lock engaging at contact 0.5, stop 37; the locked ankle settling with the network's, stop 41,
    # the library's default declared; a contact release more than 3 cm from the network's ankle leaving on the step's arc,
    # stop 43) and its own filter (the rotations' lag compensation 1.0; fast.emw's 0.4 is not taken over).
    assert meta["foot_lock"] == {"blend_out_frames": 3, "swing_clearance": 0.02, "max_drift": 0.25, "max_turn": 0.8,
                                 "follow_speed": 0.1, "follow_radius": 0.015, "heel_off_follow": 0.999,
                                 "heel_off_max_angle": 0.8, "blend_rotations": True, "contact_on": 0.5, "settle": True,
                                 "release_step_distance": 0.03}
    assert meta["smoothing"]["rotations"]["lag_compensation"] == 1.0
    # and its root-height filter's speed estimate at 2 Hz (stop 40; the library's 1 Hz held the crouch's exit back),
    # opening with beta 16 instead of the library's 2 while the height changes fast (stop 42: a stand-up passes sooner)
    assert meta["smoothing"]["root_height"]["d_cutoff"] == 2.0
    assert meta["smoothing"]["root_height"]["beta"] == 16.0
    assert fast_meta["smoothing"]["rotations"]["lag_compensation"] == 0.4 and "foot_lock" not in fast_meta
    h, kh = 256, 1024
    # fast.emw's 113 inputs and the four ceiling-drop inputs after them (stop 40).
    assert emw.dims_of(sd) == (117, kh, 96)
    assert meta["locomotion_inputs"] == fast_meta["locomotion_inputs"] + [
        "ceiling_drop_now", "ceiling_drop_0.25s", "ceiling_drop_0.5s", "ceiling_drop_1s"]
    for q in range(4):  # block-diagonal recurrence: member m's hidden units feed only member m's gates
        for m in range(4):
            rows = slice(q * kh + m * h, q * kh + (m + 1) * h)
            block = sd["lstm.weight_hh_l0"][rows]
            assert np.any(block[:, m * h:(m + 1) * h])
            assert not np.any(np.delete(block, np.s_[m * h:(m + 1) * h], axis=1))
