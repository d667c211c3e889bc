# envmotion.emw: the model file (.emw) writer and reader, and PyTorch state dicts <-> envmotion models.
# SPDX-License-Identifier: MIT
"""The ``.emw`` model file (docs/inference.md "Model file"): version 1, magic ``EMWMODEL``, dims,
metadata JSON, the six tensors named and shaped as PyTorch's ``nn.LSTM`` + ``nn.Linear`` state
dict, an optional self-test block (inputs and the outputs expected from zero state, checked at
load by the C++ side) and a CRC-32.

``model_bytes`` / ``write_model`` write one; ``read_model`` reads one back (checks magic, version,
shapes and CRC with messages in the C++ reader's words); ``run_torch`` is the reference forward
pass the self-test outputs come from. Needs numpy; torch only for ``run_torch``.
"""
import json
import struct
import zlib

import numpy as np

KEYS = ["lstm.weight_ih_l0", "lstm.weight_hh_l0", "lstm.bias_ih_l0", "lstm.bias_hh_l0", "linear.weight", "linear.bias"]
MAGIC = b"EMWMODEL"
VERSION = 1
ENCODINGS = ("expmap", "euler", "rot6d")


class ModelFileError(ValueError):
    """A malformed model file or state dict (the message names the file / tensor and what was found)."""


def dims_of(sd):
    """(input, hidden, output) of a state dict with the six KEYS; checks every shape and finiteness."""
    missing = [k for k in KEYS if k not in sd]
    if missing:
        raise ModelFileError("state dict lacks " + ", ".join(missing) + " (has: " + ", ".join(sorted(sd)) + ")")
    g, n_in = sd["lstm.weight_ih_l0"].shape
    if g % 4:
        raise ModelFileError("lstm.weight_ih_l0 has %d rows, not a multiple of 4 (gates i, f, g, o)" % g)
    h = g // 4
    out = sd["linear.weight"].shape[0]
    expect = {"lstm.weight_ih_l0": (4 * h, n_in), "lstm.weight_hh_l0": (4 * h, h), "lstm.bias_ih_l0": (4 * h,),
              "lstm.bias_hh_l0": (4 * h,), "linear.weight": (out, h), "linear.bias": (out,)}
    for k, shape in expect.items():
        if tuple(sd[k].shape) != shape:
            raise ModelFileError("%s has shape %s, expected %s" % (k, list(sd[k].shape), list(shape)))
        if not np.all(np.isfinite(sd[k])):
            raise ModelFileError("%s contains NaN or infinity" % k)
    return int(n_in), int(h), int(out)


def to_bf16_bits(a):
    """float32 array -> uint16 bfloat16 bits, round to nearest even (as envmotion::nn::to_bf16)."""
    u = np.ascontiguousarray(a, dtype="<f4").view("<u4").astype(np.uint64)
    u = u + 0x7FFF + ((u >> 16) & 1)
    return (u >> 16).astype("<u2")


def from_bf16_bits(b):
    return (b.astype(np.uint32) << 16).view(np.float32)


def round_bf16(sd):
    """The state dict with every value rounded to bfloat16 (what a bf16 file stores)."""
    return {k: from_bf16_bits(to_bf16_bits(v)).reshape(np.shape(v)) for k, v in sd.items()}


def numpy_state_dict(sd):
    """The six tensors of a (torch or numpy) state dict as float32 numpy arrays."""
    out = {}
    for k in KEYS:
        v = sd[k]
        if hasattr(v, "detach"):
            v = v.detach().cpu().float().numpy()
        out[k] = np.ascontiguousarray(v, dtype=np.float32)
    return out


def run_torch(sd, inputs):
    """Outputs of nn.LSTM + nn.Linear for inputs [steps, In] from zero state (float32, torch)."""
    import torch
    n_in, h, out = dims_of(sd)
    lstm = torch.nn.LSTM(n_in, h, batch_first=True)
    lin = torch.nn.Linear(h, out)
    with torch.no_grad():
        for p, k in ((lstm.weight_ih_l0, "lstm.weight_ih_l0"), (lstm.weight_hh_l0, "lstm.weight_hh_l0"),
                     (lstm.bias_ih_l0, "lstm.bias_ih_l0"), (lstm.bias_hh_l0, "lstm.bias_hh_l0"),
                     (lin.weight, "linear.weight"), (lin.bias, "linear.bias")):
            p.copy_(torch.from_numpy(np.ascontiguousarray(sd[k], dtype=np.float32)))
        y, _ = lstm(torch.from_numpy(np.ascontiguousarray(inputs, dtype=np.float32)).unsqueeze(0))
        return lin(y).squeeze(0).numpy().astype(np.float32)


def model_bytes(sd, dtype="f32", self_test=None, tolerance=1e-5, metadata=None):
    """The .emw file's bytes (version 1). self_test = (inputs [steps, In], outputs [steps, Out])."""
    n_in, h, out = dims_of(sd)
    meta = {"format": "envmotion-model", "rotation_encoding": "expmap", "input_joints": [], "output_joints": [],
            "normalisation": {}, "sensor": {}}
    meta.update(metadata or {})
    if meta["rotation_encoding"] not in ENCODINGS:
        raise ModelFileError("rotation_encoding must be one of %s" % (ENCODINGS,))
    if dtype not in ("f32", "bf16"):
        raise ModelFileError("dtype must be f32 or bf16, found %r" % dtype)
    meta_b = json.dumps(meta, separators=(",", ":")).encode("utf-8")
    b = bytearray()
    b += MAGIC
    b += struct.pack("<8I", VERSION, 1 if dtype == "bf16" else 0, n_in, h, out, len(KEYS),
                     1 if self_test is not None else 0, len(meta_b))
    b += meta_b
    for k in KEYS:
        a = np.asarray(sd[k])
        name = k.encode()
        b += struct.pack("<I", len(name)) + name
        b += struct.pack("<I", a.ndim) + struct.pack("<%dI" % a.ndim, *a.shape)
        b += (to_bf16_bits(a) if dtype == "bf16" else np.ascontiguousarray(a, dtype="<f4")).tobytes()
    if self_test is not None:
        x, y = self_test
        b += b"TEST" + struct.pack("<If", x.shape[0], tolerance)
        b += np.ascontiguousarray(x, dtype="<f4").tobytes() + np.ascontiguousarray(y, dtype="<f4").tobytes()
    b += struct.pack("<I", zlib.crc32(bytes(b)) & 0xFFFFFFFF)
    return bytes(b)


def write_model(path, sd, dtype="f32", metadata=None, self_test_inputs=None, tolerance=1e-5):
    """Writes an .emw: sd (numpy or torch state dict), the self-test outputs computed by torch
    from the weights as stored (rounded first for bf16). Returns the number of bytes."""
    sd = numpy_state_dict(sd)
    stored = sd if dtype == "f32" else round_bf16(sd)
    st = None
    if self_test_inputs is not None and len(self_test_inputs):
        st = (np.asarray(self_test_inputs, np.float32), run_torch(stored, self_test_inputs))
    data = model_bytes(stored, dtype, st, tolerance, metadata)
    with open(path, "wb") as f:
        f.write(data)
    return len(data)


def read_model(path):
    """(state dict of float32 numpy arrays, metadata dict, self_test (inputs, outputs, tolerance) or None, dtype)."""
    with open(path, "rb") as f:
        b = f.read()
    src = str(path)
    if b[:8] != MAGIC:
        raise ModelFileError("%s: not an envmotion model file: magic at offset 0 should be 'EMWMODEL', found '%s'"
                             % (src, b[:8].decode("latin-1")))
    if len(b) < 44:
        raise ModelFileError("%s: truncated at offset %d reading the header" % (src, len(b)))
    version, dt, n_in, h, out, count, flags, mlen = struct.unpack_from("<8I", b, 8)
    if version != VERSION:
        raise ModelFileError("%s: unsupported model file version %d at offset 8 (this build reads version 1)" % (src, version))
    stored_crc = struct.unpack_from("<I", b, len(b) - 4)[0]
    crc = zlib.crc32(b[:-4]) & 0xFFFFFFFF
    if stored_crc != crc:
        raise ModelFileError("%s: checksum mismatch at offset %d: stored 0x%08x, computed 0x%08x (file corrupted)"
                             % (src, len(b) - 4, stored_crc, crc))
    o = 40
    meta = json.loads(b[o:o + mlen].decode("utf-8"))
    o += mlen
    sd = {}
    for _ in range(count):
        (nl,) = struct.unpack_from("<I", b, o)
        name = b[o + 4:o + 4 + nl].decode()
        o += 4 + nl
        (nd,) = struct.unpack_from("<I", b, o)
        shape = struct.unpack_from("<%dI" % nd, b, o + 4)
        o += 4 + 4 * nd
        n = int(np.prod(shape))
        if dt == 1:
            sd[name] = from_bf16_bits(np.frombuffer(b, "<u2", n, o)).reshape(shape)
            o += 2 * n
        else:
            sd[name] = np.frombuffer(b, "<f4", n, o).reshape(shape).copy()
            o += 4 * n
    st = None
    if flags & 1:
        if b[o:o + 4] != b"TEST":
            raise ModelFileError("%s: expected the self-test block 'TEST' at offset %d" % (src, o))
        steps, tol = struct.unpack_from("<If", b, o + 4)
        o += 12
        x = np.frombuffer(b, "<f4", steps * n_in, o).reshape(steps, n_in).copy()
        o += 4 * steps * n_in
        y = np.frombuffer(b, "<f4", steps * out, o).reshape(steps, out).copy()
        st = (x, y, float(tol))
    dims_of(sd)
    return sd, meta, st, ("bf16" if dt == 1 else "f32")


def safetensors_bytes(sd, metadata=None):
    """The six tensors as a .safetensors file (u64 header length, JSON header, raw F32 data)."""
    header, blobs, off = {}, [], 0
    for k in KEYS:
        raw = np.ascontiguousarray(sd[k], dtype="<f4").tobytes()
        header[k] = {"dtype": "F32", "shape": list(np.shape(sd[k])), "data_offsets": [off, off + len(raw)]}
        blobs.append(raw)
        off += len(raw)
    if metadata:
        header["__metadata__"] = {str(a): str(v) for a, v in metadata.items()}
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    return struct.pack("<Q", len(h)) + h + b"".join(blobs)
