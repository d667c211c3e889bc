# DistributedDataParallel: 2 gloo processes under torchrun train the same model as 1 process with the same global batch.
# SPDX-License-Identifier: MIT
import json
import socket

import numpy as np
import pytest

from conftest import python_env, require, run
import synth
from envmotion import emw

ARGS = ["--hidden", "8", "--batch", "4", "--window", "5", "--epochs", "2", "--threads", "1", "--keep-last",
        "--contact-weight", "0.5", "--progress", "none"]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def torchrun(d, extra):
    # envmotion.run = torchrun (with the Python 3.11 fix for Debian's torch 1.13); static rendezvous on loopback.
    run(["/usr/bin/python3", "-m", "envmotion.run", "--nproc_per_node", "2", "--monitor_interval", "0.2",
         "--master_addr", "127.0.0.1", "--master_port", str(free_port()), "-m", "envmotion.train", "--data", d] + ARGS + extra,
        env=python_env())


@pytest.fixture(scope="module")
def two_processes(tmp_path_factory):
    """One uninterrupted run of 2 gloo processes (both epochs): what both tests compare against,
    started once (each torchrun launch imports torch in three processes)."""
    require("torch", "the PyTorch trainer and its parity tests need it")
    tmp = tmp_path_factory.mktemp("ddp")
    d = synth.make_dataset(str(tmp / "s.emds"))
    out, log = str(tmp / "two.emw"), str(tmp / "two.jsonl")
    torchrun(d, ["--out", out, "--step-log", log])
    return d, out, log


def test_two_gloo_processes_equal_one_process(tmp_path, two_processes):
    d, two, two_log = two_processes
    one = str(tmp_path / "one.emw")
    run(["/usr/bin/python3", "-m", "envmotion.train", "--data", d, "--out", one, "--step-log", str(tmp_path / "one.jsonl")] + ARGS,
        env=python_env())
    a, _, _, _ = emw.read_model(one)
    b, mb, _, _ = emw.read_model(two)
    assert mb["training"]["processes"] == 2
    worst = 0.0
    for k in emw.KEYS:
        worst = max(worst, float((np.abs(a[k] - b[k]) / np.maximum(1.0, np.abs(a[k]))).max()))
    assert worst < 1e-5, worst
    la = [json.loads(x) for x in open(tmp_path / "one.jsonl")]
    lb = [json.loads(x) for x in open(two_log)]
    assert len(la) == len(lb) == 34  # 2 epochs of 17 (tests/python/test_train.py, ARGS)
    assert max(abs(x["loss"] - y["loss"]) / x["loss"] for x, y in zip(la, lb)) < 1e-5
    # The dev loss (dev streams split over the processes, sums all-reduced) too.
    _, ma, _, _ = emw.read_model(one)
    for ea, eb in zip(ma["training"]["history"], mb["training"]["history"]):
        assert abs(ea["dev_loss"] - eb["dev_loss"]) <= 1e-5 * ea["dev_loss"]
    print("largest weight difference after 34 updates: %.2e" % worst)


def test_resume_under_torchrun_equals_an_uninterrupted_run(tmp_path, two_processes):
    """2 gloo processes stopped after the first epoch and resumed from rank 0's checkpoint (every
    rank loads it) give the weights of 2 processes that ran both epochs at once."""
    d, full, _ = two_processes
    half, resumed = (str(tmp_path / n) for n in ("half.emw", "resumed.emw"))
    # The first epoch's 17 updates (same --epochs, so the same cosine schedule), then the rest.
    torchrun(d, ["--max-steps", "17", "--out", half])
    torchrun(d, ["--resume", half + ".ckpt", "--out", resumed, "--step-log", str(tmp_path / "resumed.jsonl")])
    steps = [json.loads(x)["step"] for x in open(tmp_path / "resumed.jsonl")]
    assert len(steps) == 17 and min(steps) > 17, steps  # it continued; it did not train from the start
    a, ma, _, _ = emw.read_model(full)
    b, mb, _, _ = emw.read_model(resumed)
    assert mb["training"]["processes"] == 2
    worst = max(float((np.abs(a[k] - b[k]) / np.maximum(1.0, np.abs(a[k]))).max()) for k in emw.KEYS)
    assert worst < 1e-6, worst
    assert [e["train_loss"] for e in ma["training"]["history"]] == pytest.approx(
        [e["train_loss"] for e in mb["training"]["history"]], rel=1e-6)
