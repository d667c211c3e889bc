#!/usr/bin/python3
"""Export a PyTorch nn.LSTM + nn.Linear state_dict to an envmotion model file (.emw).

usage: /usr/bin/python3 tools/export_torch.py --state-dict SD.pt --out M.emw
           [--dtype f32|bf16] [--self-test-steps 32] [--seed 0] [--tolerance 1e-5]
           [--rotation-encoding expmap|euler|rot6d] [--metadata extra.json]
           [--safetensors SD.safetensors] [--npz SD.npz]

SD.pt is a torch.save of a dict with the keys lstm.weight_ih_l0, lstm.weight_hh_l0,
lstm.bias_ih_l0, lstm.bias_hh_l0, linear.weight, linear.bias (their sizes define the dims).
The self-test block holds `--self-test-steps` random inputs (uniform in [-1, 1], seeded) and the
outputs PyTorch computes for them statefully from zero state; envmotion checks them at load.
--safetensors / --npz also write the same six tensors in those formats (read by
envmotion::io::read_safetensors / read_npz). The file format is in docs/inference.md.
Needs only the standard library, numpy and torch (Debian: python3-torch, python3-numpy); the writer is
envmotion.emw from python/ (the package `python3 -m envmotion.train` uses too).
"""
import argparse
import os
import sys

import numpy as np

# The model-file writer lives in the Python package (python/envmotion/emw.py), shared with envmotion.train.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
from envmotion.emw import (ENCODINGS, KEYS, dims_of, from_bf16_bits, model_bytes, run_torch,  # noqa: E402,F401
                           safetensors_bytes, to_bf16_bits)


def load_state_dict(path):
    import torch
    sd = torch.load(path, map_location="cpu")
    if not isinstance(sd, dict):
        raise SystemExit("%s: expected a dict of tensors (torch.save(model.state_dict())), found %s" % (path, type(sd)))
    return {k: v.detach().cpu().float().numpy().astype(np.float32) for k, v in sd.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--state-dict", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--dtype", choices=["f32", "bf16"], default="f32")
    ap.add_argument("--self-test-steps", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tolerance", type=float, default=1e-5)
    ap.add_argument("--rotation-encoding", choices=ENCODINGS, default="expmap")
    ap.add_argument("--metadata", help="JSON file merged into the metadata block")
    ap.add_argument("--safetensors")
    ap.add_argument("--npz")
    a = ap.parse_args(argv)
    sd = load_state_dict(a.state_dict)
    n_in, h, out = dims_of(sd)
    sd = {k: sd[k] for k in KEYS}
    meta = {"rotation_encoding": a.rotation_encoding, "producer": "tools/export_torch.py"}
    if a.metadata:
        with open(a.metadata) as f:
            meta.update(json.load(f))
    stored = sd if a.dtype == "f32" else {k: from_bf16_bits(to_bf16_bits(v)) for k, v in sd.items()}
    self_test = None
    if a.self_test_steps > 0:
        rng = np.random.default_rng(a.seed)
        x = rng.uniform(-1.0, 1.0, size=(a.self_test_steps, n_in)).astype(np.float32)
        self_test = (x, run_torch(stored, x))  # expected outputs of the weights as stored
    data = model_bytes(stored, a.dtype, self_test, a.tolerance, meta)
    with open(a.out, "wb") as f:
        f.write(data)
    if a.safetensors:
        with open(a.safetensors, "wb") as f:
            f.write(safetensors_bytes(sd, {"producer": "tools/export_torch.py"}))
    if a.npz:
        np.savez(a.npz, **sd)  # uncompressed (ZIP_STORED) .npy members named after the keys
    print("wrote %s: [in=%d, hidden=%d, out=%d], %s, self-test %d steps (%d bytes)"
          % (a.out, n_in, h, out, a.dtype, a.self_test_steps, len(data)))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ValueError as e:  # envmotion.emw.ModelFileError: a bad state dict, said in one line
        sys.exit(str(e))
