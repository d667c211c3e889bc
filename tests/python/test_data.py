# envmotion.data and envmotion.rng against the C++ side: .emds round trip and errors, the initial weights.
# SPDX-License-Identifier: MIT
import json
import os
import struct

import numpy as np
import pytest

from conftest import run
import synth
from envmotion import data as emdata
from envmotion import emw
from envmotion.rng import SplitMix64, random_lstm_dense


def test_round_trip_is_a_memory_map(tmp_path):
    p = synth.make_dataset(str(tmp_path / "s.emds"))
    ds = emdata.read_dataset(p)
    assert isinstance(ds.inputs, np.memmap) and isinstance(ds.targets, np.memmap)
    assert ds.frames == 358 and ds.input_dim == 8 and ds.target_dim == 12
    assert ds.locomotion_inputs == ["speed_forward", "turn_rate"] and ds.contact_targets == ["contact_left", "contact_right"]
    assert [t.frames for t in ds.takes] == [47, 61, 35, 90, 52, 73] and [t.split for t in ds.takes].count("dev") == 1
    # The last target row is the last 12 floats of the file.
    with open(p, "rb") as f:
        f.seek(-48, os.SEEK_END)
        tail = np.frombuffer(f.read(), "<f4")
    assert np.array_equal(ds.targets[-1], tail)


def test_cpp_reader_accepts_the_python_writer(tmp_path, cli):
    p = synth.make_dataset(str(tmp_path / "s.emds"))
    rep = json.loads(run([cli, "dataset", "info", p]).stdout)
    assert rep["frames"] == 358 and rep["train_frames"] == 323 and rep["dev_frames"] == 35
    assert rep["contact_targets"] == ["contact_left", "contact_right"]


def _patched(tmp_path, edit_header=None, tail=b"", cut=0):
    p = synth.make_dataset(str(tmp_path / "s.emds"))
    b = open(p, "rb").read()
    hsize = struct.unpack_from("<Q", b, 8)[0]
    h = json.loads(b[16:16 + hsize])
    body = b[16 + hsize:]
    if edit_header:
        edit_header(h)
    raw = json.dumps(h).encode()
    out = b[:4] + b[4:8] + struct.pack("<Q", len(raw)) + raw + body + tail
    if cut:
        out = out[:-cut]
    q = str(tmp_path / "bad.emds")
    open(q, "wb").write(out)
    return q


@pytest.mark.parametrize("case,expect", [
    ("magic", "bytes 0-3: expected magic 'EMDS', found 'XMDS'"),
    ("version", "bytes 4-7: expected version 1, found 7"),
    ("short", "expected at least 16 bytes (magic, version, header size), found 3"),
    ("truncated", "(header field 'frames' too large for the file)"),
    ("trailing", "bytes for 358 frames of 8 + 12 floats, found 31817"),
    ("frames", "header field 'frames': expected a non-negative integer, found -4"),
    ("take", "take 't5': rows [300, first + 73) outside the 358 frames"),
    ("parent", "header field 'target_parents[1]': expected -1 (root) or a joint index below 1, found 1"),
    ("loco", "header field 'locomotion_inputs': expected the last 1 entries of 'input_names'"),
    ("nan", "input row 5, column 'Neck_r0': expected a finite value"),
])
def test_header_errors_name_the_field(tmp_path, case, expect, cli):
    if case == "magic":
        p = synth.make_dataset(str(tmp_path / "s.emds"))
        b = bytearray(open(p, "rb").read())
        b[0:1] = b"X"
        q = str(tmp_path / "bad.emds")
        open(q, "wb").write(bytes(b))
    elif case == "version":
        p = synth.make_dataset(str(tmp_path / "s.emds"))
        b = bytearray(open(p, "rb").read())
        b[4:8] = struct.pack("<I", 7)
        q = str(tmp_path / "bad.emds")
        open(q, "wb").write(bytes(b))
    elif case == "short":
        q = str(tmp_path / "bad.emds")
        open(q, "wb").write(b"EMD")
    elif case == "truncated":
        q = _patched(tmp_path, cut=4)
    elif case == "trailing":
        q = _patched(tmp_path, tail=b"\0\0\0\0")
    elif case == "frames":
        q = _patched(tmp_path, lambda h: h.update(frames=-4))
    elif case == "take":
        q = _patched(tmp_path, lambda h: h["takes"][5].update(first=300))
    elif case == "parent":
        q = _patched(tmp_path, lambda h: h.update(target_parents=[-1, 1, 1]))
    elif case == "loco":
        q = _patched(tmp_path, lambda h: h.update(locomotion_inputs=["speed_forward"]))
    else:
        p = synth.make_dataset(str(tmp_path / "s.emds"))
        ds = emdata.read_dataset(p)
        x = np.array(ds.inputs)
        x[5, 3] = np.nan
        q = str(tmp_path / "bad.emds")
        emdata.write_dataset(q, ds.header, x, np.array(ds.targets))
    with pytest.raises(emdata.DatasetError) as e:
        emdata.read_dataset(q)
    assert str(e.value).startswith(q + ": ") and expect in str(e.value)
    # The C++ reader says the same (its message is the first line of the CLI's error).
    r = __import__("subprocess").run([cli, "dataset", "info", q], capture_output=True, text=True)
    assert r.returncode != 0 and expect in r.stderr, r.stderr


def test_splitmix_matches_the_vectorised_draws():
    a, b = SplitMix64(12345), SplitMix64(12345)
    v = b.uniform_block(1000, -0.5, 0.5)
    assert np.array_equal(np.array([a.uniform(-0.5, 0.5) for _ in range(1000)]), v) and a.s == b.s


def test_initial_weights_equal_the_cpp_ones(tmp_path, cli):
    m = str(tmp_path / "r.emw")
    run([cli, "nn", "random", "--in", "7", "--hidden", "12", "--out", "5", "--seed", "9", "--init", "pytorch", "--model", m])
    sd, _, _, _ = emw.read_model(m)
    mine = random_lstm_dense(7, 12, 5, 9)
    for k in emw.KEYS:
        assert np.array_equal(sd[k], mine[k]), k


def test_windows_carry_each_stream_and_flag_sequence_starts(tmp_path):
    ds = emdata.read_dataset(synth.make_dataset(str(tmp_path / "s.emds")))
    train = ds.split("train")
    streams, steps, frames = emdata.epoch_plan(train, 1, 0, 4, 5)
    assert frames == sum(t.frames for t in train) == sum(n for s in streams for _, n in s)
    w = emdata.Windows(ds, streams, steps, 5)
    rows = [[] for _ in range(4)]
    for win in w:
        for b in range(4):
            rows[b] += [int(v) for v in win.mask[:, b]]
    # Every stream's mask is its frames then padding, and the whole epoch is covered once.
    for b, s in enumerate(streams):
        n = sum(k for _, k in s)
        assert rows[b] == [1] * n + [0] * (steps * 5 - n)
    # A rank's block reads the same windows as the whole batch's columns.
    w_all = emdata.Windows(ds, streams, steps, 5)
    w_r1 = emdata.Windows(ds, streams, steps, 5, 2, 4)
    for _ in range(steps):
        a, r = w_all.next_window(), w_r1.next_window()
        assert np.array_equal(a.x[:, 2:4], r.x) and np.array_equal(a.resets[:, 2:4], r.resets)


def test_even_packing_fills_every_stream_to_the_same_length(tmp_path):
    ds = emdata.read_dataset(synth.make_dataset(str(tmp_path / "s.emds"), takes=(47, 61, 35, 90, 52, 73, 200, 31)))
    train = ds.split("train")
    total = sum(t.frames for t in train)  # 554
    for batch, window in ((4, 5), (3, 7), (16, 30)):
        per = -(-total // batch)
        for epoch in range(3):
            even, steps, frames = emdata.epoch_plan(train, 5, epoch, batch, window)
            loose, loose_steps, _ = emdata.epoch_plan(train, 5, epoch, batch, window, packing="least-loaded")
            assert frames == total and steps == -(-per // window) <= loose_steps
            loads = [sum(n for _, n in s) for s in even]
            assert loads[:total // per] == [per] * (total // per) and sum(loads) == total
            # The same shuffled sequences, in the same order; only cut where a stream ends.
            tape = [(f + k, 1) for s in even for f, n in s for k in range(n)]
            assert sorted(tape) == [(t.first + k, 1) for t in train for k in range(t.frames)]
            merged = []
            for f, n in (q for s in even for q in s):
                if merged and merged[-1][0] + merged[-1][1] == f and not any(q[0] == f for s in loose for q in s):
                    merged[-1] = (merged[-1][0], merged[-1][1] + n)
                else:
                    merged.append((f, n))
            assert sorted(merged) == sorted(q for s in loose for q in s)
    # 139 frames per stream in 28 windows of 5; the least-loaded plan (pinned: the shipped models
    # were trained with it, and their README gives their update counts) ends unevenly after 33.
    assert (emdata.epoch_plan(train, 5, 0, 4, 5)[1], emdata.epoch_plan(train, 5, 0, 4, 5, packing="least-loaded")[1]) == (28, 33)
    with pytest.raises(ValueError, match="packing: expected even or least-loaded, found 'tight'"):
        emdata.epoch_plan(train, 5, 0, 4, 5, packing="tight")


def test_ranks_take_contiguous_blocks_of_streams():
    assert [emdata.rank_streams(8, r, 2) for r in range(2)] == [(0, 4), (4, 8)]
    with pytest.raises(ValueError, match=r"--batch 3 must be a multiple of the number of processes \(2\)"):
        emdata.rank_streams(3, 0, 2)


def _shards_and_whole(tmp_path, cli, data_dir):
    """One dataset from two real clips built twice by the CLI: whole, and in shards of >= 300 frames."""
    bvh = tmp_path / "bvh"
    bvh.mkdir()
    for n in ("07_01.bvh", "09_12.bvh"):
        os.symlink(os.path.join(data_dir, "mocap", "cmu", n), bvh / n)
    args = [cli, "dataset", "build", "--bvh", str(bvh), "--mirror", "--crouch-fraction", "1", "--dev-fraction", "0.5", "--threads", "2"]
    run(args + ["--out", str(tmp_path / "whole.emds")])
    run(args + ["--out", str(tmp_path / "part.emds"), "--shard-frames", "300"])
    return emdata.read_dataset(str(tmp_path / "whole.emds")), str(tmp_path / "part.shards.json")


def test_shards_read_as_the_whole_dataset(tmp_path, cli, data_dir):
    whole, manifest = _shards_and_whole(tmp_path, cli, data_dir)
    files = emdata.shard_files(manifest)
    assert len(files) >= 3 and [os.path.basename(f) for f in files] == ["part-%05d.emds" % k for k in range(len(files))]
    ds = emdata.read_dataset(manifest)
    assert ds.files == files and ds.frames == whole.frames and len(ds.takes) == len(whole.takes)
    assert [(t.name, t.first, t.frames, t.split) for t in ds.takes] == [(t.name, t.first, t.frames, t.split) for t in whole.takes]
    assert np.array_equal(np.asarray(ds.inputs), np.asarray(whole.inputs))
    assert np.array_equal(np.asarray(ds.targets), np.asarray(whole.targets))
    assert np.array_equal(ds.input_std, whole.input_std) and np.array_equal(ds.target_mean, whole.target_mean)
    assert "shard" not in ds.build
    # A take's rows are a view of its shard's memory map; each shard is a valid file on its own.
    t = ds.takes[-1]
    assert isinstance(ds.inputs[t.first:t.first + t.frames], np.memmap)
    assert np.array_equal(ds.targets[t.first + 3], whole.targets[t.first + 3])
    one = [emdata.read_dataset(f) for f in files]
    assert [s.build["shard"]["index"] for s in one] == list(range(len(files)))
    assert all(np.array_equal(s.input_mean, whole.input_mean) for s in one)
    assert sum(s.frames for s in one) == whole.frames
    # The same windows as from the whole file (the list of files works as the manifest does).
    listed = emdata.read_dataset(files)
    streams, steps, _ = emdata.epoch_plan(ds.split("train"), 1, 0, 4, 30)
    for a, b in zip(emdata.Windows(listed, streams, steps, 30), emdata.Windows(whole, streams, steps, 30)):
        assert np.array_equal(a.x, b.x) and np.array_equal(a.t, b.t) and np.array_equal(a.mask, b.mask)
    # Shards of another dataset do not mix in.
    other = str(tmp_path / "other.emds")
    run([cli, "dataset", "build", "--bvh", str(tmp_path / "bvh"), "--no-sensor", "--out", other])
    with pytest.raises(emdata.DatasetError, match="other.emds: header field 'input_dim': expected the same as in"):
        emdata.read_dataset([files[0], other])
