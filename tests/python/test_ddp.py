# DistributedDataParallel: 2 gloo processes under torchrun train the same model as 1 process with the same global batch.
# SPDX-License-Identifier: MIT
import json
import socket

import numpy as np
import pytest

from conftest import python_env, run
import synth
from envmotion import emw

ARGS = ["--hidden", "8", "--batch", "4", "--window", "5", "--epochs", "2", "--threads", "1", "--keep-last",
        "--contact-weight", "0.5", "--progress", "none"]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_gloo_processes_equal_one_process(tmp_path, torch):
    d = synth.make_dataset(str(tmp_path / "s.emds"))
    one, two = str(tmp_path / "one.emw"), str(tmp_path / "two.emw")
    run(["/usr/bin/python3", "-m", "envmotion.train", "--data", d, "--out", one, "--step-log", str(tmp_path / "one.jsonl")] + ARGS,
        env=python_env())
    # envmotion.run = torchrun (with the Python 3.11 fix for Debian's torch 1.13); static rendezvous on loopback.
    run(["/usr/bin/python3", "-m", "envmotion.run", "--nproc_per_node", "2", "--monitor_interval", "0.2",
         "--master_addr", "127.0.0.1", "--master_port", str(free_port()), "-m", "envmotion.train",
         "--data", d, "--out", two, "--step-log", str(tmp_path / "two.jsonl")] + ARGS, env=python_env())
    a, _, _, _ = emw.read_model(one)
    b, mb, _, _ = emw.read_model(two)
    assert mb["training"]["processes"] == 2
    worst = 0.0
    for k in emw.KEYS:
        worst = max(worst, float((np.abs(a[k] - b[k]) / np.maximum(1.0, np.abs(a[k]))).max()))
    assert worst < 1e-5, worst
    la = [json.loads(x) for x in open(tmp_path / "one.jsonl")]
    lb = [json.loads(x) for x in open(tmp_path / "two.jsonl")]
    assert len(la) == len(lb) == 42
    assert max(abs(x["loss"] - y["loss"]) / x["loss"] for x, y in zip(la, lb)) < 1e-5
    # The dev loss (dev streams split over the processes, sums all-reduced) too.
    _, ma, _, _ = emw.read_model(one)
    for ea, eb in zip(ma["training"]["history"], mb["training"]["history"]):
        assert abs(ea["dev_loss"] - eb["dev_loss"]) <= 1e-5 * ea["dev_loss"]
    print("largest weight difference after 42 updates: %.2e" % worst)



def test_resume_under_torchrun_equals_an_uninterrupted_run(tmp_path, torch):
    """2 gloo processes stopped after the first epoch and resumed from rank 0's checkpoint (every
    rank loads it) give the weights of 2 processes that ran both epochs at once."""
    d = synth.make_dataset(str(tmp_path / "s.emds"))

    def torchrun(extra):
        run(["/usr/bin/python3", "-m", "envmotion.run", "--nproc_per_node", "2", "--monitor_interval", "0.2",
             "--master_addr", "127.0.0.1", "--master_port", str(free_port()), "-m", "envmotion.train", "--data", d] + ARGS + extra,
            env=python_env())

    full, half, resumed = (str(tmp_path / n) for n in ("full.emw", "half.emw", "resumed.emw"))
    torchrun(["--out", full])
    # The first epoch's 21 updates (same --epochs, so the same cosine schedule), then the rest.
    torchrun(["--max-steps", "21", "--out", half])
    torchrun(["--resume", half + ".ckpt", "--out", resumed, "--step-log", str(tmp_path / "resumed.jsonl")])
    steps = [json.loads(x)["step"] for x in open(tmp_path / "resumed.jsonl")]
    assert len(steps) == 21 and min(steps) > 21, steps  # it continued; it did not train from the start
    a, ma, _, _ = emw.read_model(full)
    b, mb, _, _ = emw.read_model(resumed)
    assert mb["training"]["processes"] == 2
    worst = max(float((np.abs(a[k] - b[k]) / np.maximum(1.0, np.abs(a[k]))).max()) for k in emw.KEYS)
    assert worst < 1e-6, worst
    assert [e["train_loss"] for e in ma["training"]["history"]] == pytest.approx(
        [e["train_loss"] for e in mb["training"]["history"]], rel=1e-6)
