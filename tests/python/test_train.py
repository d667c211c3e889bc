# The PyTorch trainer against the C++ trainer, itself (resume), and the C++ driver running its model.
# SPDX-License-Identifier: MIT
import csv
import json
import os

import numpy as np
import pytest

from conftest import SOURCE, in_ci, python_env, run
import synth
from envmotion import emw

# Every loss term the C++ trainer has: per-joint weight, root-height weight, contact outputs
# (Brier score with their weight), the velocity term, locomotion inputs; 25 updates cross an epoch
# boundary (17 per epoch with the even packing: 323 train frames on 4 streams = 81 per stream, 17
# windows of 5; 21 with the least-loaded packing).
ARGS = ["--hidden", "8", "--batch", "4", "--window", "5", "--epochs", "2", "--max-steps", "25", "--threads", "1",
        "--root-weight", "0.5", "--contact-weight", "0.7", "--velocity-weight", "0.3", "--joint-weight", "Spine=2",
        "--progress", "none"]


def py_train(args, env=None):
    return run(["/usr/bin/python3", "-m", "envmotion.train"] + args, env=env or python_env())


def steps(path):
    return [json.loads(line) for line in open(path)]


@pytest.mark.parametrize("packing,per_epoch", [("even", 17), ("least-loaded", 21)])
def test_cpp_and_python_trainers_give_the_same_losses(tmp_path, cli, torch, packing, per_epoch):
    d = synth.make_dataset(str(tmp_path / "s.emds"))
    args = ARGS + ["--packing", packing]
    run([cli, "train", "--data", d, "--out", str(tmp_path / "cpp.emw"), "--step-log", str(tmp_path / "cpp.jsonl")] + args)
    py_train(["--data", d, "--out", str(tmp_path / "py.emw"), "--step-log", str(tmp_path / "py.jsonl")] + args)
    a, b = steps(tmp_path / "cpp.jsonl"), steps(tmp_path / "py.jsonl")
    assert len(a) == len(b) == 25 and [s["epoch"] for s in b] == [0] * per_epoch + [1] * (25 - per_epoch)
    worst = 0.0
    for x, y in zip(a, b):
        assert x["step"] == y["step"] and x["lr"] == pytest.approx(y["lr"], rel=1e-12)
        worst = max(worst, abs(x["loss"] - y["loss"]) / abs(x["loss"]))
        assert y["grad_norm"] == pytest.approx(x["grad_norm"], rel=1e-4)
    assert worst < 1e-4, worst
    print("largest relative loss difference over 25 updates: %.2e" % worst)
    # Both model files: the same metadata (but who made them) and nearly the same weights.
    sa, ma, _, _ = emw.read_model(tmp_path / "cpp.emw")
    sb, mb, _, _ = emw.read_model(tmp_path / "py.emw")
    assert {k for k in ma if ma[k] != mb.get(k)} == {"producer", "training"}
    assert ma["training"]["packing"] == mb["training"]["packing"] == packing
    assert set(mb["training"]) - set(ma["training"]) == {"processes"}
    assert (ma["training"]["exported"], ma["training"]["exported_epoch"]) == (mb["training"]["exported"], mb["training"]["exported_epoch"])
    assert ma["training"]["dataset"] == mb["training"]["dataset"] and "build_seconds" not in ma["training"]["dataset"]
    for k in emw.KEYS:
        assert np.abs(sa[k] - sb[k]).max() < 1e-5, k
    assert mb["contact_channels"] == [10, 11] and mb["locomotion_inputs"] == ["speed_forward", "turn_rate"]
    # The C++ side loads the Python model and passes its self-test.
    assert "PASS" in run([cli, "nn", "verify", "--model", str(tmp_path / "py.emw")]).stdout


@pytest.mark.parametrize("part", ["position", "velocity"])
def test_position_term_gradients_agree_with_the_cpp_trainer(tmp_path, cli, torch, part):
    """The position term, per frame or its cross-frame part alone: PyTorch's autograd through its
    own forward kinematics against the C++ trainer's analytic gradient (train::PositionTerm,
    TbpttEngine::position_velocity_term), update by update."""
    d = synth.make_dataset(str(tmp_path / "s.emds"))
    weight = ["--position-weight", "20"] if part == "position" else ["--position-velocity-weight", "300"]
    pos = weight + ["--position-joint", "Spine", "--position-joint", "Head"]
    run([cli, "train", "--data", d, "--out", str(tmp_path / "plain.emw"), "--step-log", str(tmp_path / "plain.jsonl")] + ARGS)
    run([cli, "train", "--data", d, "--out", str(tmp_path / "cpp.emw"), "--step-log", str(tmp_path / "cpp.jsonl")] + ARGS + pos)
    py_train(["--data", d, "--out", str(tmp_path / "py.emw"), "--step-log", str(tmp_path / "py.jsonl")] + ARGS + pos)
    plain, a, b = steps(tmp_path / "plain.jsonl"), steps(tmp_path / "cpp.jsonl"), steps(tmp_path / "py.jsonl")
    assert len(a) == len(b) == 25
    # The term is a real part of the loss and of the gradient (not lost in the tolerance below).
    assert a[0]["loss"] > 1.2 * plain[0]["loss"] and abs(a[0]["grad_norm"] - plain[0]["grad_norm"]) > 0.1 * plain[0]["grad_norm"]
    for x, y in zip(a, b):
        assert x["loss"] == pytest.approx(y["loss"], rel=1e-4)
        assert y["grad_norm"] == pytest.approx(x["grad_norm"], rel=1e-4)
    _, ma, _, _ = emw.read_model(tmp_path / "cpp.emw")
    _, mb, _, _ = emw.read_model(tmp_path / "py.emw")
    key = "position_weight" if part == "position" else "position_velocity_weight"
    assert ma["training"][key] == mb["training"][key] == float(weight[1])
    assert ma["training"]["position_joints"] == mb["training"]["position_joints"] == ["Spine", "Head"]


def test_resume_equals_an_uninterrupted_run(tmp_path, torch):
    d = synth.make_dataset(str(tmp_path / "s.emds"))
    base = ["--data", d, "--hidden", "8", "--batch", "4", "--window", "5", "--threads", "1", "--progress", "none", "--keep-last"]
    py_train(base + ["--epochs", "2", "--out", str(tmp_path / "full.emw")])
    # Stopped after the first epoch's 17 updates (same --epochs, so the same cosine schedule).
    py_train(base + ["--epochs", "2", "--max-steps", "17", "--out", str(tmp_path / "half.emw")])
    py_train(base + ["--epochs", "2", "--resume", str(tmp_path / "half.emw.ckpt"), "--out", str(tmp_path / "resumed.emw")])
    a, ma, _, _ = emw.read_model(tmp_path / "full.emw")
    b, mb, _, _ = emw.read_model(tmp_path / "resumed.emw")
    for k in emw.KEYS:
        assert np.array_equal(a[k], b[k]), k
    assert [e["train_loss"] for e in ma["training"]["history"]] == [e["train_loss"] for e in mb["training"]["history"]]


def test_bad_options_and_files_fail_with_a_message(tmp_path, torch):
    d = synth.make_dataset(str(tmp_path / "s.emds"))
    import subprocess
    r = subprocess.run(["/usr/bin/python3", "-m", "envmotion.train", "--data", d, "--out", str(tmp_path / "m.emw"),
                        "--joint-weight", "Knee=2"], capture_output=True, text=True, env=python_env())
    assert r.returncode == 1 and "joint weight for 'Knee': no such target joint (known: Hips, Spine, Head)" in r.stderr
    open(tmp_path / "x.emds", "wb").write(b"EMDS\1\0\0\0")
    r = subprocess.run(["/usr/bin/python3", "-m", "envmotion.train", "--data", str(tmp_path / "x.emds"), "--out", "m.emw"],
                       capture_output=True, text=True, env=python_env())
    assert r.returncode == 1 and "expected at least 16 bytes (magic, version, header size), found 8" in r.stderr


def test_a_python_model_drives_in_cpp_with_torchs_outputs(tmp_path, cli, data_dir, torch):
    """dataset build (two real clips, locomotion inputs and contacts) -> Python trainer -> envmotion
    nn verify + envmotion drive --network-csv: the driver's de-normalised network outputs equal
    torch's for the driver's own inputs (1e-5)."""
    bvh = tmp_path / "bvh"
    bvh.mkdir()
    for n in ("07_01.bvh", "07_02.bvh"):
        os.symlink(os.path.join(data_dir, "mocap", "cmu", n), bvh / n)
    d = str(tmp_path / "d.emds")
    run([cli, "dataset", "build", "--bvh", str(bvh), "--out", d, "--dev-fraction", "0.5", "--locomotion", "--contacts"])
    m = str(tmp_path / "m.emw")
    py_train(["--data", d, "--out", m, "--hidden", "16", "--epochs", "2", "--batch", "4", "--threads", "1", "--progress", "none"])
    assert "PASS" in run([cli, "nn", "verify", "--model", m]).stdout
    net = str(tmp_path / "net.csv")
    run([cli, "drive", "--model", m, "--input", str(bvh / "07_01.bvh"), "--frames", "90", "--out", str(tmp_path / "drive"),
         "--network-csv", net])
    rows = list(csv.reader(open(net)))
    head, vals = rows[0], np.array(rows[1:], dtype=np.float64)
    xin = vals[:, [i for i, h in enumerate(head) if h.startswith("in_")]].astype(np.float32)
    yout = vals[:, [i for i, h in enumerate(head) if h.startswith("out_")]]
    sd, meta, _, _ = emw.read_model(m)
    assert xin.shape[1:] == (113,) and yout.shape[1:] == (96,) and xin.shape[0] >= 60  # the clip has 79 frames at 30 fps
    y = emw.run_torch(sd, xin).astype(np.float64)
    n = meta["normalisation"]
    y = y * np.array(n["output_std"], np.float32) + np.array(n["output_mean"], np.float32)
    err = np.abs(y - yout) / np.maximum(1.0, np.abs(yout))
    assert err.max() < 1e-5, err.max()
    print("largest driver - torch output difference over 90 frames: %.2e" % err.max())


def test_shards_train_as_the_whole_file(tmp_path, cli, data_dir, torch):
    """The Python trainer on a shard manifest: the same updates as on the unsharded file."""
    bvh = tmp_path / "bvh"
    bvh.mkdir()
    for n in ("07_01.bvh", "07_02.bvh"):
        os.symlink(os.path.join(data_dir, "mocap", "cmu", n), bvh / n)
    build = [cli, "dataset", "build", "--bvh", str(bvh), "--dev-fraction", "0.5", "--threads", "2"]
    run(build + ["--out", str(tmp_path / "d.emds")])
    run(build + ["--out", str(tmp_path / "s.emds"), "--shard-frames", "60"])
    assert os.path.exists(tmp_path / "s-00001.emds")
    base = ["--hidden", "8", "--epochs", "2", "--window", "5", "--max-steps", "6", "--batch", "4", "--threads", "1", "--progress", "none"]
    py_train(["--data", str(tmp_path / "d.emds"), "--out", str(tmp_path / "a.emw"), "--step-log", str(tmp_path / "a.jsonl")] + base)
    py_train(["--data", str(tmp_path / "s.shards.json"), "--out", str(tmp_path / "b.emw"), "--step-log", str(tmp_path / "b.jsonl")] + base)
    a, b = steps(tmp_path / "a.jsonl"), steps(tmp_path / "b.jsonl")
    assert len(a) == 6 and len({s["epoch"] for s in a}) == 2 and [s["loss"] for s in a] == [s["loss"] for s in b]


def test_blas_threads_follow_the_threads_option():
    """numpy loads the system BLAS when envmotion.train is imported, and OpenBLAS sizes its thread
    pool from OPENBLAS_NUM_THREADS only then (one thread per core by default): setting the variable
    in main() came too late, and a "1 thread" process ran 2 OpenBLAS threads (2 DDP processes: 4 on
    2 cores). limit_blas_threads tells the loaded library directly."""
    import ctypes
    from envmotion import train
    try:
        lib = ctypes.CDLL("libblas.so.3", mode=os.RTLD_NOLOAD)
        get = lib.openblas_get_num_threads
    except (OSError, AttributeError):
        msg = "the loaded libblas.so.3 is not OpenBLAS (Debian: libopenblas0-pthread, tools/install_deps.sh)"
        if in_ci():
            pytest.fail("CI=true: " + msg)
        pytest.skip(msg)
    before = get()
    try:
        assert train.limit_blas_threads(1)
        assert get() == 1
        if (os.cpu_count() or 1) >= 2:
            assert train.limit_blas_threads(2)
            assert get() == 2
    finally:
        lib.openblas_set_num_threads(before)
