"""Physically feasible grasps and placements (README, "Studies"): a grasp nearer the failed joint's
axis than ``min_lever``, or bases nearer than the sum of their footprint radii, is an infeasible
cell: marked, never an optimum nor tied, and the feasible cells' numbers are those of the same
study without the check. The lever arms here come from the DH file by an independent numpy
forward kinematics, not from ``Robot.lever_arm``."""

import json
import re
import tomllib
from html import unescape
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopws.report.site import build_site
from coopws.study import feasibility
from coopws.study.config import parse_study
from coopws.study.dataset import load_dataset
from coopws.study.run import precompute

from .support import SMALL

ROOT = Path(__file__).resolve().parents[1]
MIN_LEVER = 0.05
RADII = {"ur5": 0.075, "ur10": 0.095}
UR5 = {
    "name": "tinyur5",
    "robot1": "ur5",
    "robot2": ["ur5", "ur10"],
    "samples": 150,
    "seed": 1,
    "delta": [0.1, 0.16, 0.6, 1.0],  # 0.1: both overlap; 0.16: only the UR10 (0.075 + 0.095)
    "a": [0.01, 0.2, 0.6, 1.0],
    "segments": ["1", "2", "3", "tool"],
    "lam": [0.0, "1/3", 1.0],
    "maps": {"resolution": 2, "slices": []},
}
# what the feasibility check may change: the optimum, and what is measured against it
AGAINST_OPTIMUM = ("tied", "diff_se", "is_optimum")


def _dh(theta, d, a, alpha):
    """A standard DH row's transform Rz(θ) Tz(d) Tx(a) Rx(α)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def dh_levers(path: Path, q: np.ndarray) -> dict[str, callable]:
    """For each declared segment of a standard-DH file, a -> the distance of P(a) from the axis of
    the joint moving its body (z_{k-1} through o_{k-1}) at joint angles q, by FK of the DH rows."""
    arm = tomllib.loads(path.read_text())
    frames = [np.eye(4)]
    for row, angle in zip(arm["joints"], q):
        frames.append(frames[-1] @ _dh(angle, row["d"], row["a"], np.radians(row["alpha_deg"])))
    out = {}
    for seg in arm["segments"]:
        k = seg["body"]
        start, end = ((frames[k] @ np.append(seg[e], 1.0))[:3] for e in ("start", "end"))
        origin, axis = frames[k - 1][:3, 3], frames[k - 1][:3, 2]

        def lever(a, start=start, end=end, origin=origin, axis=axis):
            return float(np.linalg.norm(np.cross(start + a * (end - start) - origin, axis)))

        out[seg["label"]] = lever
    return out


LEVERS = dh_levers(ROOT / "coopws" / "data" / "robots" / "ur5.toml", np.zeros(3))


def test_the_lever_arm_is_the_same_in_every_configuration():
    """P(a) lies on the failed joint's body: its distance from that joint's axis does not depend
    on q (so a study computes it once per (segment, a))."""
    rng = np.random.default_rng(5)
    for q in rng.uniform(-np.pi, np.pi, (3, 3)):
        moved = dh_levers(ROOT / "coopws" / "data" / "robots" / "ur5.toml", q)
        for label, lever in LEVERS.items():
            for a in (0.0, 0.3, 1.0):
                assert moved[label](a) == pytest.approx(lever(a), abs=1e-12)
    study = parse_study(UR5)
    for label in UR5["segments"]:
        for a in UR5["a"]:
            r1 = study.r1
            assert r1.lever_arm(r1.segment(label), a) == pytest.approx(LEVERS[label](a), abs=1e-12)


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """The tiny UR5 study's datasets with the check (min_lever, footprints) and without it."""
    out = tmp_path_factory.mktemp("feasible")
    checked = {**UR5, "min_lever": MIN_LEVER, "footprint_radius": RADII}
    return tuple(precompute(parse_study(config), out, quiet=True) for config in (checked, UR5))


@pytest.fixture(scope="module")
def both(datasets):
    """Their tables."""
    return tuple(load_dataset(d).tables for d in datasets)


def test_every_optimum_grasps_with_a_lever_and_bases_apart(both):
    checked, plain = both
    optimum = checked["optimum"]
    assert len(optimum) == 2 * 3 * 4 * 2  # count, λ, segment, helper
    for _, row in optimum.iterrows():
        assert LEVERS[row["segment"]](row["a"]) >= MIN_LEVER, row
        assert abs(row["delta"]) >= RADII["ur5"] + RADII[row["robot2"]], row
    # without the check some optimum grips within 5 cm of the axis: the check matters here
    assert any(LEVERS[r["segment"]](r["a"]) < MIN_LEVER for _, r in plain["optimum"].iterrows())


def test_the_infeasible_cells_are_marked_and_never_optimal_nor_tied(both):
    checked, _ = both
    for name in ("wf", "omega"):
        table = checked[name]
        short = np.array([LEVERS[s](a) < MIN_LEVER for s, a in zip(table["segment"], table["a"])])
        overlap = table["delta"].abs().to_numpy() < RADII["ur5"] + table["robot2"].map(RADII)
        expected = np.select(
            [short & overlap, short, overlap], ["lever+footprint", "lever", "footprint"], ""
        )
        assert (table["infeasible"].to_numpy() == expected).all(), name
        assert (table["feasible"] == (expected == "")).all(), name
        assert short.any() and overlap.any() and (expected == "").any()
    omega = checked["omega"]
    bad = omega[~omega["feasible"]]
    assert not bad["is_optimum"].any() and not bad["tied"].any()
    assert bad["omega"].isna().all()  # not tracked: no number
    wcap = checked["wcap"]
    assert (wcap["feasible"] == (wcap["delta"].abs() >= 0.075 + wcap["robot2"].map(RADII))).all()


def test_the_feasible_cells_keep_their_numbers_exactly(both):
    checked, plain = both
    for name in ("wcap", "wf", "omega"):
        keep = checked[name]["feasible"].to_numpy()
        columns = [c for c in plain[name].columns if c not in AGAINST_OPTIMUM + ("feasible",)]
        pd.testing.assert_frame_equal(
            checked[name][keep][columns].reset_index(drop=True),
            plain[name][keep][columns].reset_index(drop=True),
            check_exact=True,
        )
    assert plain["wf"]["feasible"].all() and (plain["omega"]["infeasible"] == "").all()


def test_the_check_is_a_study_input():
    """min_lever and the footprints name another dataset; the paper's studies keep theirs at 0."""
    digests = {
        parse_study({**SMALL, **extra}).digest
        for extra in ({}, {"min_lever": 0.01}, {"footprint_radius": 0.1}, {"min_lever": 0.0})
    }
    assert len(digests) == 3  # min_lever = 0 is the default
    for path in sorted(ROOT.glob("precompute/**/*.toml")):
        data = tomllib.loads(path.read_text())
        if data.get("robot1") not in ("puma3", "planar2"):
            continue
        study = parse_study(data, path.name, path.parent)
        assert study.min_lever == 0 and study.footprint1 == 0 and set(study.footprint2) == {0}
        assert (study.infeasible() == "").all(), path


def test_the_omega_page_says_what_its_numbers_assume(datasets, tmp_path):
    out = build_site([datasets[0]], tmp_path / "site")
    page = re.sub(r"\s+", " ", (out / "tinyur5-omega.html").read_text(encoding="utf-8"))
    text = unescape(re.sub(r"<[^>]+>", "", page))
    assert "min_lever = 0.05 m" in text and "ur5 0.075 m, ur10 0.095 m" in text, text[:3000]
    assert "segment 1: a = 0.01, 0.2" in text and "ur10: |δ| < 0.17 m" in text
    # the UR10's maps say why in their legend, with its own overlap distance
    for words in ("lever arm < 0.05 m", "bases overlap, |δ| < 0.17 m"):
        assert f'"name":"infeasible: {words}"' in page
    # the slider never lands on an infeasible cell: their terms are null
    payloads = re.findall(r'class="omega-data" data-fig="[^"]*">(.*?)</script>', page)
    assert payloads and any(None in sum(json.loads(p)["wf"], []) for p in payloads)


@pytest.mark.parametrize("verb", ["solve", "measure"])
def test_one_grasp_under_min_lever_is_answered_with_a_warning(verb, capsys):
    """The verbs that answer one grasp warn (one line naming --a) and answer; a study would mark
    the cell infeasible."""
    from coopws.cli.main import main
    from coopws.model import units

    args = {"solve": ["1.0", "0.5"], "measure": ["--samples", "50", "--seed", "1"]}[verb]
    grasp = ["--delta", "1.606", "--a", "0.01", "--segment", "2"]
    for min_lever, warned in (("0", False), ("0.05", True)):
        units._said.clear()  # each warning is said once per process
        assert main([verb, "planar2", *args, *grasp, "--min-lever", min_lever]) == 0
        captured = capsys.readouterr()
        lines = [x for x in captured.err.splitlines() if "warning" in x]
        assert captured.out and len(lines) == warned, lines
        if warned:
            assert lines[0].startswith(
                "coopws: warning: --a: the grasp point is 0.01 m from joint 2"
            )
    assert main([verb, "planar2", *args, *grasp, "--min-lever", "-0.05"]) == 2
    assert "--min-lever" in capsys.readouterr().err


@pytest.mark.parametrize("label", UR5["segments"])
def test_a_grasp_exactly_min_lever_from_the_axis_is_feasible(label):
    """A cell is infeasible when its lever arm is under ``min_lever``: at exactly ``min_lever``
    (the oracle's lever of a grid a, equal to coopws's up to rounding, below it for segments 3 and
    tool) it is feasible; 1 cm along the segment it is as the oracle's lever there says (the tool
    segment runs at a constant distance from joint 3's axis)."""
    r1 = parse_study(UR5).r1
    for a in (0.15, 0.3, 0.45, 0.7, 0.9):
        lever = LEVERS[label](a)
        near = [a - 0.01, a, a + 0.01]
        expected = [LEVERS[label](b) > lever - 1e-9 for b in near]
        assert expected[1] and (label == "tool" or not expected[0])
        ok = feasibility.lever_ok(r1, [label], near, lever)[:, 0]
        assert ok.tolist() == expected, (label, a, lever)
