# A small synthetic .emds dataset for the Python tests (no real data needed; the C++ reader accepts it).
# SPDX-License-Identifier: MIT
import numpy as np

from envmotion import data as emdata


def make_dataset(path, takes=(47, 61, 35, 90, 52, 73), dev=(2,), seed=3, contacts=True, locomotion=True):
    """Inputs: 2 joints x 3 expmap values + 2 locomotion inputs; targets: 3 joints x 3 + root
    height (+ 2 contacts); takes of the given frame counts, the `dev` indices in the dev split.
    Targets are a smooth function of the inputs' history, so a network can learn them."""
    rng = np.random.default_rng(seed)
    n = sum(takes)
    tt = np.arange(n, dtype=np.float64)
    inputs = np.stack([np.sin(0.07 * tt * (k + 1) + k) + 0.1 * rng.standard_normal(n) for k in range(6)], 1)
    loco = ["speed_forward", "turn_rate"] if locomotion else []
    if loco:
        inputs = np.concatenate([inputs, np.stack([1.0 + 0.3 * np.cos(0.05 * tt), 0.2 * np.sin(0.03 * tt)], 1)], 1)
    lag = np.roll(inputs, 3, axis=0)
    tg = [0.5 * inputs[:, k % inputs.shape[1]] + 0.3 * lag[:, (k + 2) % inputs.shape[1]] for k in range(9)]
    tg.append(0.9 + 0.05 * inputs[:, 0])
    cnames = []
    if contacts:
        tg += [(inputs[:, 1] > 0).astype(np.float64), (inputs[:, 2] > 0.2).astype(np.float64)]
        cnames = ["contact_left", "contact_right"]
    targets = np.stack(tg, 1).astype(np.float32)
    inputs = inputs.astype(np.float32)
    in_names = ["SpineBase_r%d" % k for k in range(3)] + ["Neck_r%d" % k for k in range(3)] + loco
    joints = ["Hips", "Spine", "Head"]
    t_names = ["%s_r%d" % (j, k) for j in joints for k in range(3)] + ["root_height"] + cnames
    take_list, first = [], 0
    train_rows = []
    for i, f in enumerate(takes):
        split = "dev" if i in dev else "train"
        take_list.append({"name": "t%d" % i, "source": "t%d.bvh" % i, "variant": "upright", "mirrored": False, "split": split,
                          "first": first, "frames": f, "crouch_frames": 0, "sensor_on_frames": 0, "injected_delay_ms": 0.0,
                          "estimated_delay_ms": 0.0, "delay_correlation": 0.0})
        if split == "train":
            train_rows.append(np.arange(first, first + f))
        first += f
    rows = np.concatenate(train_rows)
    f32 = lambda a: [float(v) for v in a.astype(np.float32)]  # noqa: E731
    header = {"fps": 30.0, "encoding": "expmap", "with_sensor": False, "input_names": in_names, "target_names": t_names,
              "target_joints": joints, "locomotion_inputs": loco, "contact_targets": cnames, "target_parents": [-1, 0, 1],
              "target_offsets": [[0, 0, 0], [0, 0.2, 0], [0, 0.4, 0]], "sensor": None, "standing_head_top": 1.4,
              "normalisation": {"input_mean": f32(inputs[rows].mean(0)), "input_std": f32(inputs[rows].std(0) + 1e-3),
                                "target_mean": f32(targets[rows].mean(0)), "target_std": f32(targets[rows].std(0) + 1e-3)},
              "build": {"synthetic": True}, "takes": take_list}
    emdata.write_dataset(path, header, inputs, targets)
    return path
