#!/usr/bin/python3
# Training speed on this machine: the C++ trainer vs the PyTorch trainer in 1 process and in K gloo processes.
# SPDX-License-Identifier: MIT
"""usage: /usr/bin/python3 tools/bench_train_ddp.py --cli build/bin/envmotion --data D.emds [--hidden 256]
           [--processes 2] [--epochs 4] [--packing even|least-loaded] [--skip RUN ...]

Runs, one after the other on the same dataset (window 30, batch 32): `envmotion train` with 1 and
2 threads, `python3 -m envmotion.train` in one process with 1 and 2 torch threads, and K processes
with 1 thread each under torchrun (python3 -m envmotion.run, gloo); then the machine's own ceiling for K
processes: K independent single-thread processes started together, no DDP (nothing exchanged), with
batch 32 each (how K processes scale on these cores at all) and with batch 32 / K each (the same work
per process as the DDP run: what DDP could reach with a free all-reduce). Each run trains --epochs
epochs (default 4); the figure is training frames per second over the updates of every epoch but
the first (warm-up), the dev evaluation between epochs not counted (until stop 31: the second of
2 epochs only, which at batch 64 on the 14,230-frame build is 6-8 updates). Prints one JSON object with
the CPU, the load average before each run and the ratios. Used for the table in docs/python.md.
"""
import argparse
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
PY = os.path.join(HERE, "..", "python")


def cpu_name():
    for line in open("/proc/cpuinfo"):
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor()


def steady_fps(log):
    """Training frames/s over every epoch but the first, and the number of updates in the log.
    Each step-log line carries its epoch's running frames/s, so an epoch's last line is that
    epoch's figure; every epoch covers all train frames once, so the epochs' combined figure is the
    harmonic mean of theirs."""
    lines = [json.loads(x) for x in open(log)]
    last = {}
    for x in lines:
        last[x["epoch"]] = x["frames_per_second"]
    later = [f for e, f in sorted(last.items()) if e > 0]
    return len(later) / sum(1.0 / f for f in later), len(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--hidden", type=int, default=256)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--epochs", type=int, default=4, help="epochs per run; the figure is over all but the first (>= 2)")
    ap.add_argument("--packing", choices=["even", "least-loaded"], default="even",
                    help="how the trainers lay sequences on the streams (least-loaded: the plan before stop 31)")
    ap.add_argument("--skip", nargs="*", default=[], help="names of runs to leave out")
    a = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=PY)
    if a.epochs < 2:
        ap.error("--epochs: expected at least 2 (the first is warm-up), found %d" % a.epochs)
    # The figure is over the epochs after the first (warm-up); the dev evaluation between epochs is not in it.
    common = ["--data", a.data, "--hidden", str(a.hidden), "--epochs", str(a.epochs), "--progress", "none", "--packing", a.packing]
    tmp = tempfile.mkdtemp(prefix="bench_train_ddp_")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    torch_1 = [sys.executable, "-m", "envmotion.train", "--threads", "1"]
    ddp = [sys.executable, "-m", "envmotion.run", "--nproc_per_node", str(a.processes), "--monitor_interval", "0.2",
           "--master_addr", "127.0.0.1"]
    # (name, command, K): K copies of the command start together; frames/s = the sum of theirs.
    runs = [
        ("cpp_1thread", [a.cli, "train", "--threads", "1"], 1),
        ("cpp_2threads", [a.cli, "train", "--threads", "2"], 1),
        ("torch_1process_1thread", torch_1, 1),
        ("torch_1process_2threads", [sys.executable, "-m", "envmotion.train", "--threads", "2"], 1),
        ("torch_%dprocesses_1thread" % a.processes, ddp + ["--master_port", str(port), "-m"] + torch_1[2:], 1),
        # The same per-process batch (32 each, global 64): how DDP is used to go faster.
        ("torch_%dprocesses_1thread_batch%d" % (a.processes, 32 * a.processes),
         ddp + ["--master_port", str(port + 1), "-m"] + torch_1[2:] + ["--batch", str(32 * a.processes)], 1),
        # K processes at once, no DDP: the machine's own ceiling for K processes.
        ("torch_%dindependent_1thread" % a.processes, torch_1, a.processes),
        ("torch_%dindependent_1thread_batch%d" % (a.processes, 32 // a.processes),
         torch_1 + ["--batch", str(32 // a.processes)], a.processes),
    ]
    out = {"cpu": cpu_name(), "cores": os.cpu_count(), "hidden": a.hidden, "window": 30, "batch": 32, "epochs": a.epochs, "packing": a.packing,
           "data": a.data, "runs": {}}
    for name, cmd, k in runs:
        if name in a.skip:
            continue
        load = os.getloadavg()[0]
        tags = [name] if k == 1 else ["%s_%d" % (name, i) for i in range(k)]
        logs = [os.path.join(tmp, t + ".jsonl") for t in tags]
        procs = [subprocess.Popen(cmd + common + ["--out", os.path.join(tmp, t + ".emw"), "--step-log", log], env=env,
                                  stdout=subprocess.DEVNULL) for t, log in zip(tags, logs)]
        for p in procs:
            if p.wait() != 0:
                raise SystemExit("%s: a process failed (%d)" % (name, p.returncode))
        each = [steady_fps(log) for log in logs]
        out["runs"][name] = {"frames_per_second": round(sum(f for f, _ in each), 1), "updates": each[0][1],
                             "load_before": round(load, 2), "load_after": round(os.getloadavg()[0], 2)}
        if k > 1:
            out["runs"][name]["per_process"] = [round(f, 1) for f, _ in each]
        print(name, out["runs"][name], file=sys.stderr, flush=True)
    r = out["runs"]
    if "torch_1process_1thread" in r:
        for name, _, k in runs:
            if k > 1 and name in r:
                out[name + "_vs_1process_1thread"] = round(
                    r[name]["frames_per_second"] / r["torch_1process_1thread"]["frames_per_second"], 2)
    k = "torch_%dprocesses_1thread" % a.processes
    if k in r and "torch_1process_1thread" in r:
        out["ddp_speedup_vs_1process_1thread"] = round(r[k]["frames_per_second"] / r["torch_1process_1thread"]["frames_per_second"], 2)
    if k in r and "torch_1process_2threads" in r:
        out["ddp_speedup_vs_1process_2threads"] = round(r[k]["frames_per_second"] / r["torch_1process_2threads"]["frames_per_second"], 2)
    kw = "torch_%dprocesses_1thread_batch%d" % (a.processes, 32 * a.processes)
    if kw in r and "torch_1process_1thread" in r:
        out["ddp_batch%d_speedup_vs_1process_1thread" % (32 * a.processes)] = round(
            r[kw]["frames_per_second"] / r["torch_1process_1thread"]["frames_per_second"], 2)
    if "cpp_2threads" in r and k in r:
        out["cpp_2threads_vs_ddp"] = round(r["cpp_2threads"]["frames_per_second"] / r[k]["frames_per_second"], 1)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
