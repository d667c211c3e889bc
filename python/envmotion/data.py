# envmotion.data: .emds datasets through numpy memory maps, and the C++ trainer's truncated-BPTT windows.
# SPDX-License-Identifier: MIT
"""Reading envmotion datasets (``.emds``, written by ``envmotion dataset build``) from Python.

``read_dataset(path)`` maps the two float32 arrays of the file with ``numpy.memmap`` (nothing is
copied: a rank that reads a tenth of the takes touches a tenth of the pages) after checking the
header as ``envmotion::dataset::parse_dataset`` does, with the same error texts
(``DatasetError``, a ``ValueError``). ``write_dataset`` writes the same format (tests, tools).

``epoch_plan`` / ``Windows`` reproduce ``train::Trainer``'s epochs exactly: the train takes
shuffled with the C++ SplitMix64 seeded by (seed, epoch), cut into sequences with a random first
cut, laid end to end on ``batch`` streams (least-loaded first), and cut into windows of
``window`` frames. Each window gives, time-major (frame t of stream b at [t, b]):
normalised inputs, normalised targets, the loss mask (1 = a frame, 0 = padding after a stream's
end) and the reset flags (1 = the stream starts a new sequence at this frame: zero its LSTM
state first). A rank of a K-process run takes the contiguous block of batch / K streams
``[rank * batch / K, (rank + 1) * batch / K)`` and reads only their rows.

File layout (little-endian): "EMDS" | u32 version (1) | u64 header bytes | header (UTF-8 JSON) |
float32 inputs [frames][input_dim] | float32 targets [frames][target_dim].
"""
import json
import os
from dataclasses import dataclass, field

import numpy as np

from .rng import MASK, SplitMix64

EMDS_VERSION = 1
ENCODINGS = ("expmap", "euler", "rot6d")
LOCOMOTION_FEATURES = ("speed_forward", "speed_sideways", "turn_rate", "ahead_0.25s_x", "ahead_0.25s_z",
                       "ahead_0.5s_x", "ahead_0.5s_z", "ahead_1s_x", "ahead_1s_z", "ceiling_ahead_0.25s",
                       "ceiling_ahead_0.5s", "ceiling_ahead_1s",
                       "ceiling_behind_0.25m", "ceiling_behind_0.5m", "ceiling_behind_0.75m", "ceiling_drop_now",
                       "ceiling_drop_0.25s", "ceiling_drop_0.5s", "ceiling_drop_1s")


def values_per_joint(encoding):
    return 6 if encoding == "rot6d" else 3


class DatasetError(ValueError):
    """A malformed .emds file; the message names the file, the field or byte range, expected and found."""


@dataclass
class Take:
    name: str
    source: str
    variant: str
    mirrored: bool
    split: str
    first: int
    frames: int
    crouch_frames: int = 0
    sensor_on_frames: int = 0
    injected_delay_ms: float = 0.0
    estimated_delay_ms: float = 0.0
    delay_correlation: float = 0.0


@dataclass
class Dataset:
    """An .emds file: header fields plus the two arrays as read-only memory maps."""
    path: str
    fps: float
    encoding: str
    input_dim: int
    target_dim: int
    with_sensor: bool
    input_names: list
    target_names: list
    target_joints: list
    locomotion_inputs: list
    contact_targets: list
    target_parents: list
    target_offsets: list
    sensor: object
    standing_head_top: float
    input_mean: np.ndarray
    input_std: np.ndarray
    target_mean: np.ndarray
    target_std: np.ndarray
    build: object
    takes: list
    inputs: np.ndarray   # [frames, input_dim] float32 (memmap)
    targets: np.ndarray  # [frames, target_dim] float32 (memmap)
    header: dict = field(default_factory=dict)
    files: list = field(default_factory=list)  # the .emds file(s) read, in row order

    @property
    def frames(self):
        return self.inputs.shape[0]

    def split(self, name):
        return [t for t in self.takes if t.split == name]


def _dump(v):
    return json.dumps(v, separators=(",", ":"))


def _is_uint(v):
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def read_dataset(path, check_finite=True):
    """Reads and checks an .emds file (errors as envmotion::dataset::read_dataset's). The arrays
    are memory-mapped, not copied; check_finite scans them once in blocks (the C++ reader's
    check), which reads the whole file: turn it off for a rank that reads only its part.

    ``path`` may also be a list of .emds files or a shard manifest (``*.json``, written by
    ``envmotion dataset build --shard-frames N``): the shards are read as one dataset
    (``read_shards``)."""
    if isinstance(path, (list, tuple)):
        return read_shards(path, check_finite)
    if os.fspath(path).endswith(".json"):
        return read_shards([path], check_finite)
    return _read_file(path, check_finite)


def shard_files(manifest):
    """The .emds files a shard manifest (``data.shards.json``) lists, in row order, as paths beside it."""
    src = os.fspath(manifest)
    try:
        with open(src, "rb") as f:
            m = json.loads(f.read().decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        m = None
    if not isinstance(m, dict):
        raise DatasetError(src + ": expected a JSON object (a shard manifest)")
    if m.get("format") != "envmotion-dataset-shards":
        raise DatasetError(src + ": field 'format': expected \"envmotion-dataset-shards\", found " +
                           (_dump(m["format"]) if "format" in m else "nothing"))
    shards = m.get("shards")
    if not isinstance(shards, list) or not shards:
        raise DatasetError(src + ": field 'shards': expected a non-empty array")
    out = []
    for s in shards:
        if not isinstance(s, dict) or not isinstance(s.get("file"), str):
            raise DatasetError(src + ": field 'shards': expected objects with a 'file' name")
        out.append(os.path.join(os.path.dirname(src), s["file"]))
    return out


class ShardRows:
    """The rows of several memory-mapped shards as one read-only [frames, dim] float32 array for
    reading: ``rows[a:b]`` inside one shard (a take never spans two) is a view of that shard's
    memory map, nothing is copied; a range across shards, a row index or ``np.asarray(rows)``
    copies what it returns."""

    def __init__(self, parts):
        self.parts = parts
        self.starts = np.cumsum([0] + [p.shape[0] for p in parts])
        self.shape = (int(self.starts[-1]), parts[0].shape[1])
        self.dtype = parts[0].dtype
        self.ndim = 2

    def __len__(self):
        return self.shape[0]

    def _part(self, row):
        k = int(np.searchsorted(self.starts, row, side="right")) - 1
        return min(max(k, 0), len(self.parts) - 1)

    def __getitem__(self, key):
        if isinstance(key, slice) and key.step in (None, 1):
            a, b, _ = key.indices(self.shape[0])
            if b <= a:
                return np.zeros((0, self.shape[1]), self.dtype)
            k, last = self._part(a), self._part(b - 1)
            if k == last:
                off = int(self.starts[k])
                return self.parts[k][a - off:b - off]
            return np.concatenate([self[int(max(a, self.starts[j])):int(min(b, self.starts[j + 1]))] for j in range(k, last + 1)])
        if isinstance(key, (int, np.integer)):
            r = int(key) + (self.shape[0] if key < 0 else 0)
            if not 0 <= r < self.shape[0]:
                raise IndexError("row %d outside the %d frames" % (int(key), self.shape[0]))
            k = self._part(r)
            return self.parts[k][r - int(self.starts[k])]
        return np.asarray(self)[key]

    def __array__(self, dtype=None, copy=None):
        a = np.concatenate(self.parts) if self.parts else np.zeros(self.shape, self.dtype)
        return a if dtype is None else a.astype(dtype)


# Header fields every shard of one dataset shares (all but frames, takes and build).
_SHARED_FIELDS = ("fps", "input_dim", "target_dim", "encoding", "with_sensor", "input_names", "target_names", "target_joints",
                  "locomotion_inputs", "contact_targets", "target_parents", "target_offsets", "sensor", "standing_head_top",
                  "normalisation")


def read_shards(paths, check_finite=True):
    """Several .emds files (the shards of one dataset, in row order; a ``*.json`` entry is a shard
    manifest and stands for its files) as one Dataset: every file checked as read_dataset does,
    their headers equal but for frames, takes and build.shard (envmotion::dataset::read_datasets'
    error otherwise), takes with first rows counted from the first shard, and inputs / targets
    ``ShardRows`` over the shards' memory maps: a rank reads only the pages of the rows its
    streams use, whichever shards they are in."""
    files = []
    for p in paths:
        files.extend(shard_files(p) if os.fspath(p).endswith(".json") else [os.fspath(p)])
    if not files:
        raise DatasetError("read_shards: no files given")
    parts = [_read_file(f, check_finite) for f in files]
    first = parts[0]
    takes, offset = [], 0
    for f, d in zip(files, parts):
        for key in _SHARED_FIELDS:
            if d.header.get(key) != first.header.get(key):
                raise DatasetError("%s: header field '%s': expected the same as in %s (shards of one dataset)" % (f, key, files[0]))
        for t in d.takes:
            takes.append(Take(**{**t.__dict__, "first": t.first + offset}))
        offset += d.frames
    build = dict(first.build) if isinstance(first.build, dict) else first.build
    if isinstance(build, dict):
        build.pop("shard", None)
    header = dict(first.header)
    header["frames"], header["build"] = offset, build
    header["takes"] = [dict(t.__dict__) for t in takes]
    return Dataset(path=os.fspath(paths[0]) if len(paths) == 1 else files[0], fps=first.fps, encoding=first.encoding,
                   input_dim=first.input_dim, target_dim=first.target_dim, with_sensor=first.with_sensor,
                   input_names=first.input_names, target_names=first.target_names, target_joints=first.target_joints,
                   locomotion_inputs=first.locomotion_inputs, contact_targets=first.contact_targets,
                   target_parents=first.target_parents, target_offsets=first.target_offsets, sensor=first.sensor,
                   standing_head_top=first.standing_head_top, input_mean=first.input_mean, input_std=first.input_std,
                   target_mean=first.target_mean, target_std=first.target_std, build=build, takes=takes,
                   inputs=ShardRows([d.inputs for d in parts]), targets=ShardRows([d.targets for d in parts]),
                   header=header, files=files)


def _read_file(path, check_finite=True):
    src = os.fspath(path)

    def fail(what):
        raise DatasetError(src + ": " + what)

    size = os.path.getsize(src)
    with open(src, "rb") as f:
        head = f.read(16)
        if size < 16:
            fail("expected at least 16 bytes (magic, version, header size), found %d" % size)
        if head[:4] != b"EMDS":
            fail("bytes 0-3: expected magic 'EMDS', found '%s'" % head[:4].decode("latin-1"))
        version = int.from_bytes(head[4:8], "little")
        hsize = int.from_bytes(head[8:16], "little")
        if version != EMDS_VERSION:
            fail("bytes 4-7: expected version %d, found %d" % (EMDS_VERSION, version))
        if hsize > size - 16:
            fail("header size %d exceeds the file (%d bytes)" % (hsize, size))
        raw = f.read(hsize)
    try:
        h = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        h = None
    if not isinstance(h, dict):
        fail("header (bytes 16-%d): expected a JSON object" % (16 + hsize))

    def need(key):
        if key not in h:
            fail("header: missing field '%s'" % key)
        return h[key]

    def get_size(key):
        x = need(key)
        if not _is_uint(x):
            fail("header field '%s': expected a non-negative integer, found %s" % (key, _dump(x)))
        return x

    def typed(key, kind, what):
        x = need(key)
        if not isinstance(x, kind) or isinstance(x, bool) and kind is not bool:
            fail("header: [json.exception.type_error.302] type must be %s, but is %s (field '%s')" % (what, type(x).__name__, key))
        return x

    def strings(key, x=None):
        x = need(key) if x is None else x
        if not isinstance(x, list) or not all(isinstance(s, str) for s in x):
            fail("header field '%s': expected an array of strings" % key)
        return list(x)

    def floats(key, x):
        if not isinstance(x, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x):
            fail("header field 'normalisation': '%s' expected an array of numbers" % key)
        return np.asarray(x, dtype=np.float64).astype(np.float32)

    if need("format") != "envmotion-dataset":
        fail("header field 'format': expected \"envmotion-dataset\", found " + _dump(need("format")))
    frames = get_size("frames")
    input_dim = get_size("input_dim")
    target_dim = get_size("target_dim")
    if input_dim == 0 or target_dim == 0:
        fail("header: expected input_dim and target_dim > 0")
    enc = need("encoding")
    if enc not in ENCODINGS:
        fail("header field 'encoding': expected expmap, euler or rot6d, found " + _dump(enc))
    fps = float(typed("fps", (int, float), "number"))
    with_sensor = typed("with_sensor", bool, "boolean")
    input_names = strings("input_names")
    target_names = strings("target_names")
    if len(input_names) != input_dim or len(target_names) != target_dim:
        fail("header: expected one name per input and target value (%d, %d), found %d and %d"
             % (input_dim, target_dim, len(input_names), len(target_names)))
    target_joints = strings("target_joints")
    loco = strings("locomotion_inputs", h["locomotion_inputs"]) if "locomotion_inputs" in h else []
    contacts = strings("contact_targets", h["contact_targets"]) if "contact_targets" in h else []
    if len(loco) > len(input_names) or (loco and input_names[len(input_names) - len(loco):] != loco):
        fail("header field 'locomotion_inputs': expected the last %d entries of 'input_names'" % len(loco))
    for n in loco:
        if n not in LOCOMOTION_FEATURES:
            fail("header field 'locomotion_inputs': unknown feature '%s'" % n)
    if contacts and (len(contacts) != 2 or target_dim != len(target_joints) * values_per_joint(enc) + 3
                     or target_names[-2] != contacts[0] or target_names[-1] != contacts[1]):
        fail("header field 'contact_targets': expected 2 names equal to the last 2 'target_names' (after root_height)")
    parents = need("target_parents")
    if not isinstance(parents, list) or len(parents) != len(target_joints):
        fail("header field 'target_parents': expected an array of %d parent indices (one per target joint), found %s"
             % (len(target_joints), ("%d values" % len(parents)) if isinstance(parents, list) else _dump(parents)))
    for j, p in enumerate(parents):
        if not isinstance(p, int) or isinstance(p, bool) or p < -1 or p >= j:
            fail("header field 'target_parents[%d]': expected -1 (root) or a joint index below %d, found %s" % (j, j, _dump(p)))
    offsets = need("target_offsets")
    if not isinstance(offsets, list) or not all(isinstance(o, list) and len(o) == 3 for o in offsets):
        fail("header field 'target_offsets': expected an array of [x, y, z] offsets")
    sensor = need("sensor")
    standing = float(typed("standing_head_top", (int, float), "number"))
    n = need("normalisation")
    if not isinstance(n, dict) or any(k not in n for k in ("input_mean", "input_std", "target_mean", "target_std")):
        fail("header field 'normalisation': expected statistics of input_dim / target_dim entries")
    im, isd = floats("input_mean", n["input_mean"]), floats("input_std", n["input_std"])
    tm, tsd = floats("target_mean", n["target_mean"]), floats("target_std", n["target_std"])
    if im.size != input_dim or isd.size != input_dim or tm.size != target_dim or tsd.size != target_dim:
        fail("header field 'normalisation': expected statistics of input_dim / target_dim entries")
    build = need("build")
    takes = []
    for t in need("takes"):
        if not isinstance(t, dict):
            fail("header field 'takes': expected objects")
        name = t.get("name", "?")
        for key in ("name", "source", "variant", "mirrored", "split", "injected_delay_ms", "estimated_delay_ms", "delay_correlation"):
            if key not in t:
                fail("header: [json.exception.out_of_range.403] key '%s' not found (take '%s')" % (key, name))

        def take_size(key):
            x = t.get(key)
            if not _is_uint(x):
                fail("take '%s' field '%s': expected a non-negative integer, found %s" % (name, key, _dump(x)))
            return x

        ti = Take(name=name, source=t["source"], variant=t["variant"], mirrored=bool(t["mirrored"]), split=t["split"],
                  first=take_size("first"), frames=take_size("frames"), crouch_frames=take_size("crouch_frames"),
                  sensor_on_frames=take_size("sensor_on_frames"), injected_delay_ms=float(t["injected_delay_ms"]),
                  estimated_delay_ms=float(t["estimated_delay_ms"]), delay_correlation=float(t["delay_correlation"]))
        if ti.first > frames or ti.frames > frames - ti.first:
            fail("take '%s': rows [%d, first + %d) outside the %d frames" % (ti.name, ti.first, ti.frames, frames))
        takes.append(ti)
    row_bytes = (input_dim + target_dim) * 4
    data_bytes = size - 16 - hsize
    if frames > data_bytes // row_bytes:
        fail("expected more than the %d bytes after the header for %d frames of %d + %d floats "
             "(header field 'frames' too large for the file)" % (data_bytes, frames, input_dim, target_dim))
    expect = 16 + hsize + frames * row_bytes
    if size != expect:
        fail("expected %d bytes for %d frames of %d + %d floats, found %d" % (expect, frames, input_dim, target_dim, size))
    off = 16 + hsize
    if frames:
        inputs = np.memmap(src, dtype="<f4", mode="r", offset=off, shape=(frames, input_dim))
        targets = np.memmap(src, dtype="<f4", mode="r", offset=off + frames * input_dim * 4, shape=(frames, target_dim))
    else:
        inputs = np.zeros((0, input_dim), np.float32)
        targets = np.zeros((0, target_dim), np.float32)
    if check_finite:
        for arr, what, names in ((inputs, "input", input_names), (targets, "target", target_names)):
            block = max(1, (1 << 22) // arr.shape[1])
            for a in range(0, frames, block):
                bad = ~np.isfinite(arr[a:a + block])
                if bad.any():
                    r, c = np.argwhere(bad)[0]
                    fail("%s row %d, column '%s': expected a finite value" % (what, a + int(r), names[int(c)]))
    return Dataset(path=src, fps=fps, encoding=enc, input_dim=input_dim, target_dim=target_dim, with_sensor=with_sensor,
                   input_names=input_names, target_names=target_names, target_joints=target_joints,
                   locomotion_inputs=loco, contact_targets=contacts, target_parents=list(parents),
                   target_offsets=[list(map(float, o)) for o in offsets], sensor=sensor, standing_head_top=standing,
                   input_mean=im, input_std=isd, target_mean=tm, target_std=tsd, build=build, takes=takes,
                   inputs=inputs, targets=targets, header=h, files=[src])


def write_dataset(path, header, inputs, targets):
    """Writes an .emds file: header is the JSON object (dataset_header's fields; 'frames',
    'input_dim' and 'target_dim' are set from the arrays), inputs / targets float32 2-D arrays."""
    inputs = np.ascontiguousarray(inputs, dtype="<f4")
    targets = np.ascontiguousarray(targets, dtype="<f4")
    h = dict(header)
    h["format"] = "envmotion-dataset"
    h["version"] = EMDS_VERSION
    h["frames"] = int(inputs.shape[0])
    h["input_dim"] = int(inputs.shape[1])
    h["target_dim"] = int(targets.shape[1])
    raw = json.dumps(h, separators=(",", ":")).encode("utf-8")
    with open(path, "wb") as f:
        f.write(b"EMDS" + EMDS_VERSION.to_bytes(4, "little") + len(raw).to_bytes(8, "little"))
        f.write(raw)
        f.write(inputs.tobytes())
        f.write(targets.tobytes())


# ---- truncated-BPTT windows (train::Trainer's plan_epoch / fill / evaluate) -------------------

PACKINGS = ("even", "least-loaded")  # train::Packing, the default first


def epoch_plan(takes, seed, epoch, batch, window, sequence_windows=0, packing="even"):
    """train::Trainer::plan_epoch: (streams, steps, frames), streams[b] a list of (first, frames)
    sequences. takes: the train takes in dataset order. packing: "even" (the sequences end to end
    over all streams, cut at the stream boundaries, every stream but the last ceil(frames / batch)
    long) or "least-loaded" (each sequence whole to the least-loaded stream), as train::Packing."""
    if packing not in PACKINGS:
        raise ValueError("packing: expected %s, found '%s'" % (" or ".join(PACKINGS), packing))
    rng = SplitMix64((int(seed) * 0x9E3779B97F4A7C15 + 0x632BE59BD9B4E019 * (epoch + 1)) & MASK)
    order = list(range(len(takes)))
    for i in range(len(order), 1, -1):
        j = rng.next() % i
        order[i - 1], order[j] = order[j], order[i - 1]
    train_frames = sum(t.frames for t in takes)
    seq_len = sequence_windows * window
    if seq_len == 0:
        per = (train_frames + 2 * batch - 1) // (2 * batch)
        seq_len = max(window, (per + window - 1) // window * window)
    seqs = []
    for ti in order:
        t = takes[ti]
        a = 0
        if t.frames > seq_len:
            first_cut = 1 + rng.next() % seq_len
            seqs.append((t.first, first_cut))
            a = first_cut
        while a < t.frames:
            seqs.append((t.first + a, min(seq_len, t.frames - a)))
            a += seq_len
    streams = [[] for _ in range(batch)]
    if packing == "even":
        total = sum(n for _, n in seqs)
        per = max(1, (total + batch - 1) // batch)
        b = fill = 0
        for first, n in seqs:
            while n > 0:
                k = min(n, per - fill)
                streams[b].append((first, k))
                first, n, fill = first + k, n - k, fill + k
                if fill == per:
                    b, fill = b + 1, 0
        return streams, (per + window - 1) // window, total
    load = [0] * batch
    frames = 0
    for s in seqs:
        b = load.index(min(load))
        streams[b].append(s)
        load[b] += s[1]
        frames += s[1]
    steps = (max(load) + window - 1) // window
    return streams, steps, frames


def eval_plan(takes, batch, window):
    """train::Trainer::evaluate's streams: whole takes, longest first, on min(batch, takes) streams."""
    B = min(batch, len(takes))
    order = sorted(range(len(takes)), key=lambda i: -takes[i].frames)  # stable, as std::stable_sort
    streams = [[] for _ in range(B)]
    load = [0] * B
    for i in order:
        b = load.index(min(load))
        streams[b].append((takes[i].first, takes[i].frames))
        load[b] += takes[i].frames
    steps = (max(load) + window - 1) // window if B else 0
    return streams, steps


@dataclass
class Window:
    """One truncated-BPTT window of this rank's streams, time-major: x [T, B, In] and
    t [T, B, Out] normalised, mask [T, B] (1 = frame, 0 = padding), resets [T, B] (1 = zero the
    state before this frame), frames = mask.sum()."""
    x: np.ndarray
    t: np.ndarray
    mask: np.ndarray
    resets: np.ndarray
    frames: int


class Windows:
    """The windows of one epoch (or an evaluation) over `streams`, for streams [b0, b1) only.
    Inputs / targets are normalised on the fly from the memory maps with the dataset's
    statistics, in float32 as the C++ trainer does ((x - mean) / std)."""

    def __init__(self, ds, streams, steps, window, b0=0, b1=None):
        self.ds = ds
        self.streams = streams[b0:len(streams) if b1 is None else b1]
        self.steps = steps
        self.window = window
        self.seq = [0] * len(self.streams)
        self.off = [0] * len(self.streams)

    def __len__(self):
        return self.steps

    def __iter__(self):
        for _ in range(self.steps):
            yield self.next_window()

    def next_window(self):
        ds, T, B = self.ds, self.window, len(self.streams)
        x = np.zeros((T, B, ds.input_dim), np.float32)
        t = np.zeros((T, B, ds.target_dim), np.float32)
        mask = np.zeros((T, B), np.float32)
        resets = np.ones((T, B), np.uint8)
        for b, seqs in enumerate(self.streams):
            pos = 0
            while pos < T and self.seq[b] < len(seqs):
                first, n = seqs[self.seq[b]]
                k = min(T - pos, n - self.off[b])
                row = first + self.off[b]
                x[pos:pos + k, b] = ds.inputs[row:row + k]
                t[pos:pos + k, b] = ds.targets[row:row + k]
                mask[pos:pos + k, b] = 1.0
                resets[pos:pos + k, b] = 0
                if self.off[b] == 0:
                    resets[pos, b] = 1
                self.off[b] += k
                pos += k
                if self.off[b] == n:
                    self.seq[b] += 1
                    self.off[b] = 0
        m = mask[:, :, None] > 0
        x = np.where(m, (x - ds.input_mean) / ds.input_std, np.float32(0)).astype(np.float32, copy=False)
        t = np.where(m, (t - ds.target_mean) / ds.target_std, np.float32(0)).astype(np.float32, copy=False)
        return Window(x=x, t=t, mask=mask, resets=resets, frames=int(mask.sum()))


def rank_streams(batch, rank, world):
    """The contiguous block [b0, b1) of streams rank `rank` of `world` processes trains on."""
    if batch % world:
        raise ValueError("--batch %d must be a multiple of the number of processes (%d)" % (batch, world))
    per = batch // world
    return rank * per, (rank + 1) * per
