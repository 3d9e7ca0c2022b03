"""Pose fault-tolerance studies (README, "Pose fault tolerance studies"): the measures against numpy
recomputed here from the per-sample counts the dataset stores, the stored counts against
``api.solve_pose_failure`` called directly, resume after a kill, the site's pages, bad input."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopws import api
from coopws.report.site import build_site
from coopws.study.pose_config import parse_pose_study
from coopws.study.pose_study import pose_study

from .support import KILL_BEFORE_RENAME, TINY_POSE_STUDY, study_toml, without_systems

TINY = TINY_POSE_STUDY
LAMS = (0.0, 1.0 / 3.0, 1.0)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """(config file, dataset directory) of the tiny study, run in this process."""
    tmp = tmp_path_factory.mktemp("pose-study")
    config = tmp / "tiny.toml"
    config.write_text(study_toml(TINY))
    return config, pose_study(parse_pose_study(TINY), tmp / "datasets", quiet=True)


def table(directory: Path, name: str) -> pd.DataFrame:
    return pd.read_parquet(directory / f"{name}.parquet")


def mean_se(values: np.ndarray, volume: float) -> tuple[np.ndarray, np.ndarray]:
    values = values.astype(np.float64)
    return volume * values.mean(0), volume * values.std(0, ddof=1) / math.sqrt(values.shape[0])


def test_measures_are_the_stored_counts_statistics(tiny):
    _, directory = tiny
    meta = json.loads((directory / "metadata.json").read_text())
    counts = np.load(directory / "counts.npz")
    m1, m2, m_f = counts["m1"], counts["m2"], counts["m_f"]  # (N,), (N, H, Y, D), (N, ..., A, G, P)
    assert meta["volume"] == pytest.approx(2.386**3, rel=1e-3)  # ur5-pose's box: ±1.193 m
    V = meta["volume"]
    poses = counts["poses"]
    assert np.allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0)
    assert (np.abs(poses[:, :3]) <= 1.193 + 1e-9).all() and (m1 > 0).any()
    assert (m_f[..., 0, :] == 0).all()  # segment 1 holds nothing, at every roll
    assert (m_f <= m1.reshape(-1, 1, 1, 1, 1, 1, 1)).all()

    w1, w1_se = mean_se(m1, V)
    wcap = table(directory, "wcap")
    assert np.allclose(wcap["W1"], w1) and np.allclose(wcap["W1_se"], w1_se)
    both = np.where((m1[:, None, None, None] > 0) & (m2 > 0), m1[:, None, None, None], 0)
    cap, cap_se = mean_se(both, V)
    assert np.allclose(wcap["wcap"], cap.ravel()) and np.allclose(wcap["wcap_se"], cap_se.ravel())

    wf, omega, optimum = (
        table(directory, "wf"),
        table(directory, "omega"),
        table(directory, "optimum"),
    )
    helpers, deltas = TINY["robot2"], TINY["delta"]
    for p, roll in enumerate(TINY["roll_deg"]):
        for g, seg in enumerate(TINY["segments"]):
            for lam in LAMS:
                at_best = []
                for h, helper in enumerate(helpers):
                    held = m_f[:, h, 0, :, 0, g, p]  # (N, D): one a
                    value, se = mean_se(held, V)
                    rows = wf[
                        (wf["robot2"] == helper) & (wf["segment"] == seg) & (wf["roll"] == roll)
                    ]
                    assert np.allclose(rows["wf"], value) and np.allclose(rows["wf_se"], se)
                    per_sample = (1 - lam) * held + lam * (m1[:, None] - both[:, h, 0, :])
                    value, se = mean_se(per_sample, V)
                    sel = omega[
                        (omega["robot2"] == helper)
                        & (omega["segment"] == seg)
                        & (omega["roll"] == roll)
                        & (omega["count"] == "held")
                        & np.isclose(omega["lam"], lam)
                    ]
                    assert np.allclose(sel["omega"], value) and np.allclose(sel["omega_se"], se)
                    best = int(np.argmax(value))
                    diff, diff_se = mean_se(per_sample[:, [best]] - per_sample, V)
                    assert sel["tied"].tolist() == (diff <= 2 * diff_se + 1e-9).tolist()
                    assert sel["delta"][sel["is_optimum"]].tolist() == [deltas[best]]
                    at_best.append(per_sample[:, best])
                # the helpers ranked by their optimum, on the same samples
                best_value = [V * x.mean() for x in at_best]
                opt = optimum[
                    (optimum["segment"] == seg)
                    & (optimum["roll"] == roll)
                    & (optimum["count"] == "held")
                    & np.isclose(optimum["lam"], lam)
                ].set_index("robot2")
                first = int(np.argmax(best_value))
                assert opt.loc[helpers[first], "helper_rank"] == 1
                diff, diff_se = mean_se(at_best[first] - at_best[1 - first], V)
                assert bool(opt.loc[helpers[1 - first], "helper_tied"]) == bool(diff <= 2 * diff_se)


def test_stored_counts_are_solve_pose_failure_s(tiny):
    _, directory = tiny
    counts = np.load(directory / "counts.npz")
    reached = np.flatnonzero(counts["m1"] > 0)[:3]
    assert reached.size == 3
    poses = counts["poses"][reached]
    assert api.solve_poses("ur5-pose", poses, seed=TINY["seed"]).counts.m.tolist() == (
        counts["m1"][reached].tolist()
    )
    for h, helper in enumerate(TINY["robot2"]):
        for d, delta in enumerate(TINY["delta"]):
            for p, roll in enumerate(TINY["roll_deg"]):
                grasp = api.Grasp(delta, 0.5, "3", 180.0, api.load_robot(helper), roll)
                pf = api.solve_pose_failure("ur5-pose", poses, grasp, seed=TINY["seed"])
                assert pf.m_f.tolist() == counts["m_f"][reached, h, 0, d, 0, 1, p].tolist()
                assert pf.n_pairs.tolist() == counts["n_pairs"][reached, h, 0, d, 0, 1, p].tolist()


def test_a_run_killed_before_a_chunk_rename_resumes_to_the_same_dataset(tiny, tmp_path):
    config, reference = tiny
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(KILL_BEFORE_RENAME.format(n=3))
    path = os.pathsep.join(p for p in (str(hook), os.environ.get("PYTHONPATH", "")) if p)
    command = [sys.executable, "-m", "coopws", "precompute", str(config), "--out", str(tmp_path)]
    killed = subprocess.run(
        [*command, "--quiet"], capture_output=True, env={**os.environ, "PYTHONPATH": path}
    )
    assert killed.returncode == -signal.SIGKILL
    directory = tmp_path / reference.name
    finished = sorted(p.name for p in (directory / "chunks").glob("*.npz"))
    assert finished == ["samples_00000.npz", "samples_00001.npz"]
    assert not (directory / "metadata.json").exists()
    rerun = subprocess.run([*command, "--quiet"], capture_output=True, text=True, check=True)
    assert rerun.stdout.strip() == str(directory)
    assert "reused 2 of 4 finished chunks" in rerun.stderr
    assert not list((directory / "chunks").glob(".*.tmp*"))
    assert json.loads((directory / "metadata.json").read_text())["run"]["chunks_reused"] == 2
    for name in ("samples", "wcap", "wf", "omega", "optimum"):
        pd.testing.assert_frame_equal(table(reference, name), table(directory, name))
    for key, stored in np.load(reference / "counts.npz").items():
        assert np.array_equal(stored, np.load(directory / "counts.npz")[key]), key


def test_the_site_has_the_pose_study_pages(tiny, tmp_path):
    _, directory = tiny
    out = build_site([directory], tmp_path / "public")
    measures = (out / "tiny-pose-pose-measures.html").read_text()
    assert "uniform in SO(3)" in measures and "socket · Rx(180°)" in measures
    said = " ".join(measures.split())
    assert "the best of 6 such points (the fewest step attempts to 100 probe poses)" in said
    assert "tracked with the sign nearer p*'s" in said
    assert "|Wf|(δ, a, φ) per failure case" in measures and "tiny-pose-pose-wcap" in measures
    assert "The best socket over (ψ, δ, a, φ)" in measures
    # each distinct arm's system and start (a UR5 and a UR10: 8 solutions each), as solved
    systems = json.loads((directory / "metadata.json").read_text())["systems"]
    assert [s["start_solutions"] for s in systems] == [8, 8]
    own = [api.pose_system(api.load_robot(name)) for name in ("ur5-pose", "ur10-pose")]
    assert [s["equations"] for s in systems] == [[str(e) for e in o.equations] for o in own]
    assert [s["degrees"] for s in systems] == [[3] * 6 + [2] * 6] * 2
    assert said.count("Start-solve statistics") == 2
    for s in systems:
        loops = s["start_stats"]["monodromy_loops"]
        assert f"grew 8 start solutions from 1 witness solution by {loops} monodromy" in said
    overall = pd.read_parquet(out / "data" / "tiny-pose-pose-optimum-overall.parquet")
    pd.testing.assert_frame_equal(overall, table(directory, "optimum_overall"))
    for roll in ("0", "90"):
        omega = (out / f"tiny-pose-roll{roll}-omega.html").read_text()
        assert f"tiny-pose-roll{roll}-omega-held-seg3-r2ur10-pose" in omega
        assert (out / f"tiny-pose-roll{roll}-helpers.html").is_file()
        assert f"tiny-pose-roll{roll}-omega.html" in (out / "index.html").read_text()
    wf = pd.read_csv(
        out / "data" / "tiny-pose-pose-wf.csv", dtype={"segment": str, "infeasible": str}
    )
    wf["infeasible"] = wf["infeasible"].fillna("")  # a CSV's empty field reads as NaN
    pd.testing.assert_frame_equal(wf, table(directory, "wf"), check_dtype=False)


def test_a_study_written_before_studies_kept_their_systems_still_has_its_pages(tiny, tmp_path):
    """A pose study whose metadata has no "systems" (written by an older coopws): its measures
    page, without the systems' section."""
    old = without_systems(tiny[1], tmp_path)
    measures = (build_site([old], tmp_path / "public") / "tiny-pose-pose-measures.html").read_text()
    assert "The best socket over" in measures and "Start-solve statistics" not in measures


@pytest.mark.parametrize(
    "change, field",
    [
        ({"roll_deg": [0.0, float("nan")]}, "roll_deg"),
        ({"roll_deg": [0.0, float("inf")]}, "roll_deg"),
        ({"robot2": ["ur5-pose", "ur5"]}, "robot2[2]"),
        ({"segments": ["3", "7"]}, "segments"),
        ({"sampler": "halton"}, "sampler"),
        ({"replicates": 1, "sampler": "sobol"}, "replicates"),
        ({"rolls": [0.0]}, "rolls"),
        ({"kind": "pose"}, "kind"),
        ({"robot1": "ur5"}, "robot1"),
    ],
)
def test_bad_pose_study_configs_are_one_line_exit_2(change, field, tmp_path):
    config = tmp_path / "bad.toml"
    config.write_text(study_toml({**TINY, **change}))
    out = subprocess.run(
        [sys.executable, "-m", "coopws", "precompute", str(config), "--out", str(tmp_path / "d")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2 and out.stdout == "", out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], out.stderr
    value = next(iter(change.values()))
    shown = value[-1] if isinstance(value, list) else value
    assert str(shown) in lines[0], out.stderr
    assert not (tmp_path / "d").exists()
