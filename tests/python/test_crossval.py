# tools/crossval.py: two recipes on held-out splits, end to end on real clips with tiny networks.
# SPDX-License-Identifier: MIT
import json
import os
import subprocess

from conftest import SOURCE, run
from envmotion import emw

TOOL = os.path.join(SOURCE, "tools", "crossval.py")


def test_two_recipes_on_two_splits_give_one_table(tmp_path, cli, data_dir, torch):
    bvh = tmp_path / "bvh"
    bvh.mkdir()
    for n in ("07_01.bvh", "07_04.bvh", "09_12.bvh", "05_01.bvh", "02_01.bvh"):
        os.symlink(os.path.join(data_dir, "mocap", "cmu", n), bvh / n)
    tiny = "--hidden 8 --epochs 1 --threads 1"
    out = tmp_path / "cv"
    r = run(["/usr/bin/python3", TOOL, "--cli", cli, "--bvh", str(bvh), "--out", str(out), "--splits", "1,2", "--seeds", "3,5",
             "--no-recorded", "--data-dir", data_dir, "--network-alone",
             "--recipe", "a:--locomotion --contacts:" + tiny, "--recipe", "b:--locomotion --contacts --mirror:" + tiny,
             "--recipe", "a3:--locomotion --contacts:" + tiny + ":blend_out_frames=1,max_root_distance=0.2:lag_compensation=0.5;beta=16"])
    res = json.load(open(out / "crossval.json"))
    assert res["splits"] == [1, 2] and [x["name"] for x in res["recipes"]] == ["a", "b", "a3"]
    # a3 shares a's dataset and ensemble (trained once) and declares the foot-lock settings it was given.
    assert not (out / "a3_split1.emds").exists() and not (out / "a3_split1_m3.emw").exists()
    _, meta3, _, _ = emw.read_model(out / "a3_split1_smoothing.emw")
    assert meta3["foot_lock"] == {"blend_out_frames": 1, "max_root_distance": 0.2}
    assert meta3["smoothing"]["rotations"]["lag_compensation"] == 0.5
    assert meta3["smoothing"]["root_height"]["beta"] == 16.0  # after the ';': nn smoothing --root-height
    # The training seeds are the ones asked for, not 1..N.
    assert (out / "a_split1_m3.emw").exists() and (out / "a_split1_m5.emw").exists() and not (out / "a_split1_m1.emw").exists()
    assert res["seeds"] == [3, 5] and res["members"] == 2
    for s in ("1", "2"):
        a, a3 = res["runs"][s]["a"], res["runs"][s]["a3"]
        assert a3["dev_takes"] == a["dev_takes"] and a3["upright_cm"] != a["upright_cm"]
    report3 = json.load(open(out / "a3_split1_eval" / "report.json"))
    assert report3["rows"][0]["foot_lock"]["blend_out_frames"] == 1
    # --network-alone: a second row of the same model with the three post-network stages off.
    assert [r["name"] for r in report3["rows"]] == ["a3", "a3-net"]
    for s in ("1", "2"):
        a, net = res["runs"][s]["a"], res["runs"][s]["a-net"]
        assert net["dev_takes"] == a["dev_takes"] and net["skating_pct"] != a["skating_pct"]
        # A one-epoch network does not crouch by itself: alone its head is in the ceiling, the safety net keeps it out,
        # and the crouch lags are the mocap's too (the same takes) beside the row's own.
        assert net["crouch_penetration_pct"] > 50 and a["crouch_penetration_pct"] < net["crouch_penetration_pct"]
        assert net["mocap_crouch_exit_frames"] == a["mocap_crouch_exit_frames"] and a["mocap_crouch_exit_frames"] > 0
        assert a["crouch_onset_frames"] is not None and a["mocap_crouch_onset_frames"] < 0
    for s in ("1", "2"):
        a, b = res["runs"][s]["a"], res["runs"][s]["b"]
        # The same dev takes for both recipes of a split; an upright MPJPE and skating for each.
        assert a["dev_takes"] == b["dev_takes"] and a["dev_takes"]
        assert a["upright_cm"] > 0 and b["upright_cm"] > 0 and a["upright_cm"] != b["upright_cm"]
        assert 0 <= a["skating_pct"] <= 100 and a["recorded_skating_pct"] is None
    assert res["runs"]["1"]["a"]["dev_takes"] != res["runs"]["2"]["a"]["dev_takes"]  # the seed picks the dev clips
    mean = (res["runs"]["1"]["b"]["upright_cm"] + res["runs"]["2"]["b"]["upright_cm"]) / 2
    assert abs(res["summary"]["b"]["mean"]["upright_cm"] - mean) < 1e-9
    wins = sum(res["runs"][s]["b"]["upright_cm"] < res["runs"][s]["a"]["upright_cm"] for s in ("1", "2"))
    assert res["summary"]["b"]["better_than_a"]["upright_cm"] == "%d/2" % wins
    exit_mean = (res["runs"]["1"]["a"]["mocap_crouch_exit_frames"] + res["runs"]["2"]["a"]["mocap_crouch_exit_frames"]) / 2
    assert abs(res["mocap_mean"]["crouch_exit_frames"] - exit_mean) < 1e-9 and "| mean | the mocap | " in r.stdout
    assert "| better than a | b |" in r.stdout and r.stdout.count("| 1 | ") == 6
    # Two members each: the ensemble file says so.
    _, meta, _, _ = emw.read_model(out / "a_split1.emw")
    assert meta["training"]["ensemble"] == 2
    # --reuse continues a run: the dataset and members already there are kept, the numbers come back the same.
    before = os.stat(out / "a_split1_m3.emw").st_mtime_ns
    run(["/usr/bin/python3", TOOL, "--cli", cli, "--bvh", str(bvh), "--out", str(out), "--splits", "1", "--seeds", "3,5",
         "--no-recorded", "--data-dir", data_dir, "--reuse", "--recipe", "a:--locomotion --contacts:" + tiny])
    assert os.stat(out / "a_split1_m3.emw").st_mtime_ns == before
    again = json.load(open(out / "crossval.json"))
    assert again["runs"]["1"]["a"]["upright_cm"] == res["runs"]["1"]["a"]["upright_cm"]


def test_a_bad_recipe_is_refused_with_its_text(tmp_path, cli):
    r = subprocess.run(["/usr/bin/python3", TOOL, "--cli", cli, "--bvh", str(tmp_path), "--out", str(tmp_path / "o"),
                        "--recipe", "onlyname"], capture_output=True, text=True)
    assert r.returncode != 0 and "--recipe: expected NAME:DATASET_ARGS:TRAIN_ARGS[:FOOT_LOCK[:SMOOTHING]]" in r.stderr and "'onlyname'" in r.stderr


def test_hold_out_trains_without_the_subject_and_evaluates_on_its_files_alone(tmp_path, cli, data_dir, torch):
    bvh = tmp_path / "bvh"
    bvh.mkdir()
    for n in ("07_01.bvh", "07_04.bvh", "09_12.bvh", "05_01.bvh", "02_01.bvh"):
        os.symlink(os.path.join(data_dir, "mocap", "cmu", n), bvh / n)
    out = tmp_path / "cv"
    r = run(["/usr/bin/python3", TOOL, "--cli", cli, "--bvh", str(bvh), "--out", str(out), "--hold-out", "07", "--seeds", "2",
             "--no-recorded", "--data-dir", data_dir, "--recipe", "a:--locomotion --contacts:--hidden 8 --epochs 1 --threads 1"])
    res = json.load(open(out / "crossval.json"))
    assert res["splits"] == ["07"] and res["hold_out"] is True and "| subject held out | recipe |" in r.stdout
    assert sorted(os.listdir(out / "holdout_07" / "train")) == ["02_01.bvh", "05_01.bvh", "09_12.bvh"]
    assert sorted(os.listdir(out / "holdout_07" / "eval")) == ["07_01.bvh", "07_04.bvh"]
    # Evaluated on every take of the held-out subject (the whole clips, --split all) and on nothing else.
    assert res["runs"]["07"]["a"]["dev_takes"] == ["07_01", "07_01/crouch", "07_04", "07_04/crouch"]
    report = json.load(open(out / "a_subject07_eval" / "report.json"))
    assert report["split"] == "all" and report["clips"] == ["07_01.bvh", "07_04.bvh"]
    # (No manifest.csv beside this --bvh folder: no walk column, the upright takes' MPJPE is there.)
    assert res["runs"]["07"]["a"]["upright_cm"] > 0 and res["runs"]["07"]["a"]["walks_cm"] is None
    for bad, says in (("99", "--hold-out 99: no file named 99_*.bvh in "), ("7x", "--hold-out: expected different CMU subject numbers")):
        e = subprocess.run(["/usr/bin/python3", TOOL, "--cli", cli, "--bvh", str(bvh), "--out", str(tmp_path / "o"), "--hold-out", bad,
                            "--recipe", "a::"], capture_output=True, text=True)
        assert e.returncode != 0 and says in e.stderr, e.stderr
