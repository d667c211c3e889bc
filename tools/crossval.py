#!/usr/bin/python3
# Compare training recipes on several held-out splits of the data instead of the one dev split.
# SPDX-License-Identifier: MIT
"""usage: /usr/bin/python3 tools/crossval.py --cli build/bin/envmotion --bvh DIR --out DIR
           --recipe NAME:DATASET_ARGS:TRAIN_ARGS[:FOOT_LOCK[:SMOOTHING]] [--recipe ...] [--splits 1,2,3,4]
           [--members 4 | --seeds 5,6,7,8] [--network-alone] [--reuse] [--hold-out 07,02]
           [--config examples/eval/ablation.json] [--data-dir DIR] [--no-recorded]

The dev split of the shared data holds three upright walks, and one set of training seeds moves
their lower-body MPJPE by more than a centimetre (examples/models/README.md), so a recipe change
of that size cannot be seen on it. This runs each recipe on every split seed S: `envmotion dataset
build --bvh DIR --seed S DATASET_ARGS` (the seed picks the dev clips, the operator's noise and the
crouch copies), `envmotion train ... --seed k TRAIN_ARGS` for k = 1..members or each of --seeds (on top of the shipped
models' recipe: LSTM 256, 30 epochs, batch 16, lr 0.003, --velocity-weight 8, --bf16; later options
win), `python3 -m envmotion.ensemble` over the members, and `envmotion eval --seed S` of the
ensemble with the driver's defaults (the config's takes and scenes; no nearest-neighbour or mean
rows). FOOT_LOCK (optional) is what `envmotion nn foot-lock --set` writes into the ensemble before
it is evaluated, e.g. `blend_out_frames=3`: the model then declares those foot-lock settings, as a
shipped one would; SMOOTHING (optional) is what `envmotion nn smoothing --rotations` writes, e.g.
`lag_compensation=1`, and after a ';' what its `--root-height` writes, e.g. `lag_compensation=1;d_cutoff=2,beta=16`
(default.emw's filter). --network-alone adds a second eval row per recipe, NAME-net, the same model
with `network-only` (foot lock, safety net and filter off), whose crouch penetration columns say how
much of the ceiling avoidance the network does itself (issue 13: <= 5 %). --reuse keeps a dataset,
member or ensemble file already in OUT instead of making it again (to continue a run that was cut
short; the files' names are NAME_splitS.emds, NAME_splitS_mK.emw, NAME_splitS.emw). Recipes with the same DATASET_ARGS and TRAIN_ARGS share one dataset and one
ensemble per split (trained once). Every recipe of one split gets the same dev clips and training
seeds, so the per-split differences are the recipe's. Prints a table per split and the mean and the per-split wins of each
recipe against the first; writes OUT/crossval.json.

--hold-out SUBJECTS (comma-separated CMU subject numbers, instead of --splits): one split per
subject that holds out all of that subject's files (named SUBJECT_*.bvh): the dataset is built
from every other file of DIR (`--seed 1`, and `--dev-fraction 0.05` unless DATASET_ARGS give one:
the dev takes only feed the trainer's dev loss) and the ensemble evaluated on the subject's files
alone (`eval --bvh OUT/holdout_SUBJECT/eval --split all`, the manifest beside DIR). The file-held-
out splits keep other files of a held-out file's subject in training; this measures the models on
people they have never seen (docs/results/crossval_timewarp.md "Stop 43"). Example (stop 31, docs/results):

    /usr/bin/python3 tools/crossval.py --cli build/bin/envmotion --bvh ../shared/data/mocap/cmu \\
        --recipe 'base:--mirror --locomotion --contacts:' \\
        --recipe 'timewarp:--mirror --locomotion --contacts --time-warp 0.85,1.2:' --out out/cv
"""
import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.normpath(os.path.join(HERE, ".."))
BASE_TRAIN = ["--hidden", "256", "--epochs", "30", "--batch", "16", "--window", "30", "--lr", "0.003", "--threads", "2",
              "--bf16", "--velocity-weight", "8"]
# (column, where in report.json, scale): lower-body MPJPE (hips-relative, cm), skating, jitter, posture.
COLUMNS = ["upright_cm", "walks_cm", "crouch_cm", "skating_pct", "jitter", "posture_vs_mocap_pct", "recorded_skating_pct",
           "crouch_exit_frames", "crouch_onset_frames", "crouch_penetration_pct", "recorded_penetration_pct"]
LOWER_IS_BETTER = {"upright_cm", "walks_cm", "crouch_cm", "skating_pct", "jitter", "recorded_skating_pct", "crouch_penetration_pct",
                   "recorded_penetration_pct"}
# Lags are better nearer the mocap's: no "lower is better" win count for them (the table gives the mocap's in mocap_*).
NO_WINS = {"crouch_exit_frames", "crouch_onset_frames"}


def parse_recipe(text):
    """NAME:DATASET_ARGS:TRAIN_ARGS[:FOOT_LOCK[:SMOOTHING]] -> (name, dataset args, train args, foot-lock fields or '',
    smoothing fields or '': rotations[;root height])."""
    parts = text.split(":")
    if len(parts) not in (3, 4, 5) or not parts[0] or "/" in parts[0]:
        raise SystemExit("--recipe: expected NAME:DATASET_ARGS:TRAIN_ARGS[:FOOT_LOCK[:SMOOTHING]] (a NAME without '/'; "
                         "the other parts may be empty), found '%s'" % text)
    return (parts[0], shlex.split(parts[1]), shlex.split(parts[2]), (parts[3].strip() if len(parts) >= 4 else ""),
            (parts[4].strip() if len(parts) == 5 else ""))


def run(cmd, log, env=None):
    with open(log, "a") as f:
        f.write("$ " + " ".join(shlex.quote(c) for c in cmd) + "\n")
        f.flush()
        r = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=env)
    if r.returncode != 0:
        raise SystemExit("failed (%d): %s\n(see %s)" % (r.returncode, " ".join(cmd), log))


def metrics(report, name):
    """The row `name` of an `envmotion eval` report.json as the COLUMNS (None where absent)."""
    def row(group):  # the row's metrics over a group of takes, or None when the group is empty
        return next((m["metrics"] for m in report[group]["methods"] if m["name"] == name), None)
    out = {}
    for col, group in (("upright_cm", "upright_takes"), ("walks_cm", "upright_walk_takes"), ("crouch_cm", "crouch_takes")):
        d = row(group)
        out[col] = d["definitions"]["lower_mpjpe_hips_cm"] if d else None
    every = row("all")
    skating = every["definitions"]["foot_skating"]
    out["skating_pct"] = 100.0 * skating["predicted"]["share"]
    out["jitter"] = every["jitter_m_per_s3"]["predicted"]
    crouch = row("crouch_takes")
    acc = crouch["definitions"]["posture_vs_ground_truth"]["accuracy"] if crouch else None
    out["posture_vs_mocap_pct"] = 100.0 * acc if acc is not None else None
    for col, key in (("crouch_exit_frames", "crouch_exit_lag_frames"), ("crouch_onset_frames", "crouch_onset_lag_frames")):
        lag = crouch["definitions"][key] if crouch else None
        out[col] = lag["predicted"]["mean"] if lag else None
        out["mocap_" + col] = lag["ground_truth"]["mean"] if lag else None
    pen = crouch["definitions"]["ceiling_penetration"]["predicted"]["share"] if crouch else None
    out["crouch_penetration_pct"] = 100.0 * pen if pen is not None else None
    sk = fr = pf = cf = 0
    for t in report.get("recorded", []):
        d = t["methods"][name]["definitions"]
        s = d["foot_skating"]["predicted"]
        sk += s["skating_frames"]
        fr += s["frames"]
        p = d["ceiling_penetration"]["predicted"]
        pf += p["penetrating_frames"]
        cf += p["ceiling_frames"]
    out["recorded_skating_pct"] = 100.0 * sk / fr if fr else None
    out["recorded_penetration_pct"] = 100.0 * pf / cf if cf else None
    gt = skating.get("ground_truth")
    out["mocap_skating_pct"] = 100.0 * gt["share"] if gt else None
    out["mocap_jitter"] = every["jitter_m_per_s3"].get("ground_truth")
    out["dev_takes"] = sorted({t["take"] for t in report["takes"]})  # e.g. 07_04 and its copy 07_04/crouch
    return out


def net_row(name):
    """The --network-alone row of recipe `name` (an eval row name: no '/')."""
    return name + "-net"


def fmt(v):
    return "-" if v is None else "%.2f" % v


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", required=True)
    ap.add_argument("--bvh", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--recipe", action="append", required=True)
    ap.add_argument("--splits", default="1,2,3,4", help="dataset/eval seeds, comma-separated")
    ap.add_argument("--members", type=int, default=4, help="training seeds 1..N per ensemble")
    ap.add_argument("--seeds", default=None, help="the training seeds, comma-separated (instead of 1..--members), e.g. 5,6,7,8")
    ap.add_argument("--network-alone", action="store_true", help="also evaluate each ensemble with network-only (row NAME-net)")
    ap.add_argument("--reuse", action="store_true", help="keep dataset, member and ensemble files already in --out")
    ap.add_argument("--config", default=os.path.join(SOURCE, "examples", "eval", "ablation.json"))
    ap.add_argument("--data-dir", default=None, help="the eval config's $DATA (default: ENVMOTION_DATA_DIR or ../shared/data)")
    ap.add_argument("--no-recorded", action="store_true", help="leave out the config's recorded takes")
    ap.add_argument("--hold-out", default=None, help="instead of --splits: CMU subjects, comma-separated (e.g. 07,02), each held "
                    "out whole: train on the other files, evaluate on the subject's")
    a = ap.parse_args()
    recipes = [parse_recipe(r) for r in a.recipe]
    if len({r[0] for r in recipes}) != len(recipes):
        raise SystemExit("--recipe: the names must differ")
    try:
        splits = [str(int(s)) for s in a.splits.split(",")]
    except ValueError:
        raise SystemExit("--splits: expected comma-separated whole numbers, found '%s'" % a.splits)
    held = {}  # subject -> (training BVH folder, evaluation BVH folder), with --hold-out
    if a.hold_out is not None:
        splits = a.hold_out.split(",")
        if len(set(splits)) != len(splits) or not all(x.isdigit() for x in splits):
            raise SystemExit("--hold-out: expected different CMU subject numbers, comma-separated (e.g. 07,02), found '%s'" % a.hold_out)
        if not os.path.isdir(a.bvh):
            raise SystemExit("--bvh: expected a folder of .bvh files, found '%s'" % a.bvh)
        files = sorted(f for f in os.listdir(a.bvh) if f.lower().endswith(".bvh"))
        for subject in splits:
            mine = [f for f in files if f.startswith(subject + "_")]
            if not mine:
                raise SystemExit("--hold-out %s: no file named %s_*.bvh in %s" % (subject, subject, a.bvh))
            if len(mine) == len(files):
                raise SystemExit("--hold-out %s: every .bvh file of %s is that subject's; nothing is left to train on" % (subject, a.bvh))
            folders = tuple(os.path.join(a.out, "holdout_%s" % subject, part) for part in ("train", "eval"))
            for folder in folders:
                shutil.rmtree(folder, ignore_errors=True)
                os.makedirs(folder)
            for f in files:
                os.symlink(os.path.abspath(os.path.join(a.bvh, f)), os.path.join(folders[1] if f in mine else folders[0], f))
            held[subject] = folders
    manifest = os.path.join(os.path.dirname(os.path.abspath(a.bvh.rstrip("/"))), "manifest.csv")
    if a.seeds is not None:
        try:
            seeds = [int(k) for k in a.seeds.split(",")]
        except ValueError:
            raise SystemExit("--seeds: expected comma-separated whole numbers, found '%s'" % a.seeds)
        if len(set(seeds)) != len(seeds):
            raise SystemExit("--seeds: expected different seeds, found '%s'" % a.seeds)
    else:
        if a.members < 1:
            raise SystemExit("--members: expected at least 1, found %d" % a.members)
        seeds = list(range(1, a.members + 1))
    os.makedirs(a.out, exist_ok=True)
    log = os.path.join(a.out, "crossval.log")
    env_py = dict(os.environ, PYTHONPATH=os.path.join(SOURCE, "python"))
    results = {"splits": splits if held else [int(x) for x in splits], "hold_out": bool(held), "members": len(seeds), "seeds": seeds,
               "recipes": [{"name": n, "dataset_args": d, "train_args": t, "foot_lock": f, "smoothing": sm}
                           for n, d, t, f, sm in recipes], "runs": {}}

    def made(path):  # with --reuse, an output already there is kept
        return a.reuse and os.path.exists(path)

    for s in splits:
        trained = {}  # (dataset args, train args) -> this split's ensemble
        for name, dargs, targs, foot_lock, smoothing in recipes:
            t0 = time.time()
            tag = os.path.join(a.out, ("%s_subject%s" if held else "%s_split%s") % (name, s))
            key = (tuple(dargs), tuple(targs))
            if key not in trained:
                if not made(tag + ".emds"):
                    if held:
                        dev = [] if "--dev-fraction" in dargs else ["--dev-fraction", "0.05"]
                        run([a.cli, "dataset", "build", "--bvh", held[s][0], "--seed", "1"] + dev + dargs + ["--out", tag + ".emds"], log)
                    else:
                        run([a.cli, "dataset", "build", "--bvh", a.bvh, "--seed", s] + dargs + ["--out", tag + ".emds"], log)
                members = []
                for k in seeds:
                    m = "%s_m%d.emw" % (tag, k)
                    if not made(m):
                        run([a.cli, "train", "--data", tag + ".emds"] + BASE_TRAIN + ["--seed", str(k), "--progress", "none"] + targs
                            + ["--out", m], log)
                    members.append(m)
                if len(members) == 1:
                    shutil.copyfile(members[0], tag + ".emw")
                elif not made(tag + ".emw"):
                    run(["/usr/bin/python3", "-m", "envmotion.ensemble", "--out", tag + ".emw"] + members, log, env_py)
                trained[key] = tag + ".emw"
            model = trained[key]
            if foot_lock:
                declared = tag + "_foot_lock.emw"
                run([a.cli, "nn", "foot-lock", "--model", model, "--out", declared, "--set", foot_lock], log)
                model = declared
            if smoothing:
                filtered = tag + "_smoothing.emw"
                rotations, _, root_height = smoothing.partition(";")
                run([a.cli, "nn", "smoothing", "--model", model, "--out", filtered] + (["--rotations", rotations.strip()] if rotations.strip() else [])
                    + (["--root-height", root_height.strip()] if root_height.strip() else []), log)
                model = filtered
            rows = [name] + ([net_row(name)] if a.network_alone else [])
            ev = [a.cli, "eval", "--config", a.config, "--model", "%s=%s" % (name, model), "--no-nearest-neighbour",
                  "--no-mean-lower-body", "--out", tag + "_eval"]
            if held:
                ev += ["--bvh", held[s][1], "--split", "all", "--seed", "1"] + (["--manifest", manifest] if os.path.exists(manifest) else [])
            else:
                ev += ["--seed", s]
            if a.network_alone:
                ev += ["--model", "%s=%s:network-only" % (net_row(name), model)]
            if a.data_dir:
                ev += ["--data-dir", a.data_dir]
            if a.no_recorded:
                ev.append("--no-recorded")
            run(ev, log)
            with open(os.path.join(tag + "_eval", "report.json")) as f:
                report = json.load(f)
            for r in rows:
                m = metrics(report, r)
                m["seconds"] = round(time.time() - t0, 1)
                results["runs"].setdefault(s, {})[r] = m
                print("%s %s %-12s %s  (%.0f s)" % ("subject" if held else "split", s, r, "  ".join("%s %s" % (c, fmt(m[c])) for c in COLUMNS), m["seconds"]),
                      file=sys.stderr, flush=True)
    names = [n for r in recipes for n in ([r[0]] + ([net_row(r[0])] if a.network_alone else []))]
    lines = ["| %s | recipe | " % ("subject held out" if held else "split") + " | ".join(COLUMNS) + " |", "|---|---|" + "---:|" * len(COLUMNS)]
    for s in splits:
        for n in names:
            m = results["runs"][s][n]
            lines.append("| %s | %s | " % (s, n) + " | ".join(fmt(m[c]) for c in COLUMNS) + " |")
    summary = {}
    for n in names:
        mean = {}
        wins = {}
        for c in COLUMNS:
            vals = [results["runs"][s][n][c] for s in splits]
            mean[c] = sum(vals) / len(vals) if all(v is not None for v in vals) else None
            if n != names[0]:
                ref = [results["runs"][s][names[0]][c] for s in splits]
                if c in NO_WINS:
                    wins[c] = "-"
                    continue
                better = [(v < r) if c in LOWER_IS_BETTER else (v > r) for v, r in zip(vals, ref) if v is not None and r is not None]
                wins[c] = "%d/%d" % (sum(better), len(better))
        summary[n] = {"mean": mean, "better_than_%s" % names[0]: wins} if wins else {"mean": mean}
        lines.append("| mean | %s | " % n + " | ".join(fmt(mean[c]) for c in COLUMNS) + " |")
    for n in names[1:]:
        w = summary[n]["better_than_%s" % names[0]]
        lines.append("| better than %s | %s | " % (names[0], n) + " | ".join(w[c] for c in COLUMNS) + " |")
    mocap = {}
    for c in NO_WINS:  # the mocap's lags over the same crouch takes (every recipe of a split has the same takes)
        vals = [results["runs"][s][names[0]]["mocap_" + c] for s in splits]
        mocap[c] = sum(vals) / len(vals) if all(v is not None for v in vals) else None
    lines.append("| mean | the mocap | " + " | ".join(fmt(mocap[c]) if c in mocap else "" for c in COLUMNS) + " |")
    results["summary"] = summary
    results["mocap_mean"] = mocap
    results["table"] = "\n".join(lines)
    with open(os.path.join(a.out, "crossval.json"), "w") as f:
        json.dump(results, f, indent=1)
    print(results["table"])


if __name__ == "__main__":
    main()
