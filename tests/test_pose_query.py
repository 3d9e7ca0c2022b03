"""`coopws query` and `coopws view --study` on a pose study (README, "Pose fault tolerance
studies"): the optimum over (ψ, δ, a, φ) or at one roll, as the dataset's omega rows have it;
bad input is one line naming the field, exit 2."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from coopws import api
from coopws.cli.main import main
from coopws.cli.view_verb import pose_study_grasp
from coopws.study.pose_config import parse_pose_study
from coopws.study.pose_study import pose_study

from .support import TINY_POSE_STUDY as TINY

POSE = ["0.3", "0.2", "0.4", "--quat", "0", "1", "0", "0"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return pose_study(parse_pose_study(TINY), tmp_path_factory.mktemp("q") / "d", quiet=True)


def query(capsys, *args):
    assert main(["query", *map(str, args)]) == 0
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def best_cells(omega, helper, seg, lam, roll=None):
    """This test's optimum from the omega rows: the largest Ω over every roll (or one)."""
    sel = omega[
        (omega["robot2"] == helper)
        & (omega["segment"] == seg)
        & (omega["count"] == "held")
        & np.isclose(omega["lam"], lam)
    ]
    if roll is not None:
        sel = sel[sel["roll"] == roll]
    return sel, sel.loc[sel["omega"].idxmax()]


def test_query_gives_the_optimum_over_the_roll_or_at_one(dataset, capsys):
    omega = pd.read_parquet(dataset / "omega.parquet")
    records = query(capsys, dataset, "--segment", "3", "--lam", "1/3", "--json")
    assert [r["helper_rank"] for r in records] == [1, 2]
    for r in records:
        sel, best = best_cells(omega, r["robot2"], "3", 1 / 3)
        (opt,) = sel[sel["is_optimum_overall"]].itertuples()
        assert r["omega"] == pytest.approx(best["omega"]) == opt.omega
        assert (r["roll"], r["delta"], r["a"]) == (opt.roll, opt.delta, opt.a)
        assert len(r["grid"]) == len(sel) == 2 * 2  # δ × φ
        assert len(r["tied"]) == int(sel["tied_overall"].sum()) >= 1
    for roll in (0.0, 90.0):
        (r,) = query(capsys, dataset, "--segment", "3", "--lam", "0", "--robot2", "ur10-pose",
                     "--roll", roll, "--json")  # fmt: skip
        sel, best = best_cells(omega, "ur10-pose", "3", 0.0, roll)
        assert (r["roll"], r["delta"]) == (roll, best["delta"]) and len(r["grid"]) == 2
        assert len(r["tied"]) == int(sel["tied"].sum())
    assert main(["query", str(dataset), "--segment", "3", "--lam", "1"]) == 0
    text = capsys.readouterr().out
    assert "φ* = " in text and "Ω grid, φ = 90°, ψ = 180°" in text


@pytest.mark.parametrize(
    "args, field",
    [
        (["--roll", "45"], "--roll"),
        (["--segment", "7"], "--segment"),
        (["--robot2", "ur3-pose"], "--robot2"),
        (["--count", "held_free"], "--count"),
    ],
)
def test_bad_query_of_a_pose_study_is_one_line_exit_2(dataset, capsys, args, field):
    assert main(["query", str(dataset), *args]) == 2
    out = capsys.readouterr()
    assert out.out == "" and len(out.err.strip().splitlines()) == 1
    assert field in out.err and args[1] in out.err


def test_view_study_opens_the_optimum_over_the_roll(dataset):
    overall = pd.read_parquet(dataset / "optimum_overall.parquet")
    ur5 = api.load_robot("ur5-pose")
    args = {"delta": None, "a": None, "roll": None, "study": dataset, "lam": 0.0}
    grasp, row = pose_study_grasp(SimpleNamespace(**args, segment="3", robot2="ur10-pose"), ur5)
    (want,) = overall.query("count == 'held' and lam == 0 and segment == '3' and "
                            "robot2 == 'ur10-pose'").itertuples()  # fmt: skip
    assert (grasp.delta, grasp.a, grasp.roll, grasp.yaw2_deg) == (
        want.delta, want.a, want.roll, want.yaw2)  # fmt: skip
    assert grasp.robot2.name == "ur10-pose" and grasp.segment == "3"
    # no segment or helper named: the largest optimum of every segment and helper
    grasp, row = pose_study_grasp(SimpleNamespace(**args, segment=None, robot2=None), ur5)
    held = overall[(overall["count"] == "held") & (overall["lam"] == 0)]
    assert row["omega"] == held["omega"].max()


@pytest.mark.parametrize(
    "robot, args, field",
    [
        ("ur5-pose", ["--study", "D"], "coords"),
        ("ur5-pose", [*POSE, "--study", "D", "--roll", "90"], "--roll"),
        ("ur5-pose", [*POSE, "--study", "D", "--lam", "0.5"], "--lam"),
        ("ur10-pose", [*POSE, "--study", "D"], "--study"),
        ("ur5-pose", [*POSE, "--lam", "0"], "--lam"),
    ],
)
def test_bad_view_of_a_pose_study_is_one_line_exit_2(dataset, capsys, robot, args, field):
    args = [str(dataset) if a == "D" else a for a in args]
    assert main(["view", robot, *args]) == 2
    out = capsys.readouterr()
    assert out.out == "" and len(out.err.strip().splitlines()) == 1 and field in out.err


def test_a_pose_study_of_an_older_coopws_is_one_line(dataset, tmp_path, capsys):
    import shutil

    old = tmp_path / dataset.name
    shutil.copytree(dataset, old)
    (old / "optimum_overall.parquet").unlink()  # written before the optimum over the roll
    assert main(["query", str(old)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "optimum_overall.parquet" in err
    assert main(["site", "--datasets", str(old), "--out", str(tmp_path / "site")]) == 2
    assert "rerun coopws precompute" in capsys.readouterr().err
