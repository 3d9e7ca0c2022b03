"""A pose study's optimum of Ω_λ over (ψ, δ, a, φ) and its ties (README, "Pose fault tolerance
studies"), on synthetic counts whose answer is known: ``pose_tables`` reduces them as a finished
study would, no solve is run."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from coopws.study.pose_config import parse_pose_study
from coopws.study.pose_study import pose_tables

from .support import TINY_POSE_STUDY as TINY

# the tiny study's helpers and rolls, on a grid where the synthetic answer is placed
CONFIG = {**TINY, "name": "synthetic", "samples": 200, "delta": [0.8, 1.0], "a": [0.0, 1.0]}
CONFIG |= {"segments": ["3"], "lam": [0.0]}
N = CONFIG["samples"]


# the sample poses' rows (unused by the reduction) and no replicates
ROWS = (np.hstack([np.zeros((N, 3)), np.tile([1.0, 0, 0, 0], (N, 1))]), None)


def synthetic_data() -> dict[str, np.ndarray]:
    """Counts (N, H=2, Y=1, D=2, A=2, G=1, P=2) with a known optimum: for helper ur10-pose the cell
    (δ 1.0, a 0, φ 90°), which roll 0 lacks; at (δ 1.0, a 1, φ 0) a rival one sample short of it
    (a tie within 2 SE); helper ur5-pose holds the same counts (the helpers tie exactly) except
    at that optimum, 1 lower everywhere there (below the best, not tied)."""
    rng = np.random.default_rng(5)
    m1 = rng.integers(1, 9, N)
    m_f = rng.integers(0, 3, (N, 2, 1, 2, 2, 1, 2))
    m_f[:, 1, 0, 1, 0, 0, 1] += 4  # the optimum
    m_f[:, 1, 0, 1, 1, 0, 0] = m_f[:, 1, 0, 1, 0, 0, 1]
    m_f[0, 1, 0, 1, 1, 0, 0] -= 1  # its rival: a paired difference of 1/N, SE ≈ 1/N
    m_f[:, 0] = m_f[:, 1]
    m_f[:, 0, 0, 1, 0, 0, 1] -= 1
    return {
        "m1": m1,
        "postures1": m1,
        "failed1": np.zeros(N, dtype=np.int32),
        "m2": np.zeros((N, 2, 1, 2), dtype=np.int32),  # W∩ plays no part at λ = 0
        "m_f": m_f,
        "n_pairs": 2 * m_f,
        "failed_f": np.zeros((1, 2, 1, 2, 2, 1, 2), dtype=np.int64),
    }


def synthetic(config):
    """``pose_tables`` of ``synthetic_data`` and its m_f."""
    data = synthetic_data()
    return pose_tables(config, ROWS, data), data["m_f"]


@pytest.fixture(scope="module")
def tables():
    config = parse_pose_study(CONFIG)
    return config, *synthetic(config)


def test_the_optimum_ranges_over_the_roll_with_its_ties(tables):
    config, t, m_f = tables
    overall = t["optimum_overall"]
    best = overall[(overall["count"] == "held") & (overall["robot2"] == "ur10-pose")].iloc[0]
    assert (best["delta"], best["a"], best["roll"], best["yaw2"]) == (1.0, 0.0, 90.0, 180.0)
    assert best["omega"] == pytest.approx(config.volume * m_f[:, 1, 0, 1, 0, 0, 1].mean())
    assert best["n_tied"] == 2  # the optimum and its rival one sample short
    omega = t["omega"]
    sel = omega[(omega["count"] == "held") & (omega["robot2"] == "ur10-pose")]
    # every other cell is at least 1 below on most samples: not tied
    tied = sel[sel["tied_overall"]][["delta", "a", "roll"]].to_numpy().tolist()
    assert tied == [[1.0, 1.0, 0.0], [1.0, 0.0, 90.0]]
    assert sel["is_optimum_overall"].sum() == 1
    # the per-φ optimum stays: at roll 0 the rival is that roll's best
    per_roll = t["optimum"]
    at0 = per_roll[
        (per_roll["count"] == "held")
        & (per_roll["robot2"] == "ur10-pose")
        & (per_roll["roll"] == 0)
    ].iloc[0]
    assert (at0["delta"], at0["a"]) == (1.0, 1.0)
    assert sel[sel["roll"] == 0]["is_optimum"].sum() == 1


def test_the_helpers_are_ranked_on_the_optimum_over_the_roll(tables):
    _, t, _ = tables
    overall = t["optimum_overall"]
    for count in ("held", "pairs"):
        rows = overall[overall["count"] == count].set_index("robot2")
        assert (
            rows.loc["ur10-pose", "helper_rank"] == 1 and rows.loc["ur5-pose", "helper_rank"] == 2
        )
        # ur5-pose's optimum is its rival cell (its own optimum 1 lower everywhere): a paired
        # difference of 1/N against ur10-pose's, within 2 SE: tied
        assert (rows.loc["ur5-pose", "delta"], rows.loc["ur5-pose", "a"]) == (1.0, 1.0)
        assert bool(rows.loc["ur5-pose", "helper_tied"])


def test_the_free_counts_get_the_optimum_over_the_roll_as_the_counts_do():
    """With [collisions] the free counts are one more count through the same reduction: their
    optimum over (ψ, δ, a, φ), its ties, the helpers' ranking and omega's *_overall columns are
    those of a study whose counts were the free ones (m1_free and m2_free giving the gap), and
    the plain counts' rows stay as without them. The collisions block the plain optimum (φ = 90°),
    so the free one moves to its rival at φ = 0°."""
    config = parse_pose_study({**CONFIG, "lam": [0.0, 0.5]})
    data = synthetic_data()
    plain = pose_tables(config, ROWS, data)
    rng = np.random.default_rng(7)
    m_f_free = data["m_f"].copy()
    m_f_free[:, :, 0, 1, 0, 0, 1] = 0  # every pair at the plain optimum collides
    free = {
        "m1_free": data["m1"] - rng.integers(0, 2, N),
        "m2_free": rng.integers(0, 3, (N, 2, 1, 2)),
        "m_f_free": m_f_free,
        "n_pairs_free": 2 * m_f_free,
    }
    both = pose_tables(config, ROWS, {**data, **free})
    alone = pose_tables(
        config,
        ROWS,
        {
            **data,
            "m1": free["m1_free"],
            "m2": free["m2_free"],
            "m_f": m_f_free,
            "n_pairs": 2 * m_f_free,
        },
    )
    renamed = {"held_free": "held", "pairs_free": "pairs"}
    for name in ("optimum_overall", "optimum", "omega"):
        got = both[name]
        free_rows = got[got["count"].isin(renamed)].assign(count=lambda f: f["count"].map(renamed))
        pd.testing.assert_frame_equal(free_rows.reset_index(drop=True), alone[name])
        kept = got[~got["count"].isin(renamed)].reset_index(drop=True)
        pd.testing.assert_frame_equal(kept, plain[name][kept.columns])
    overall = both["optimum_overall"]
    best = overall[(overall["count"] == "held_free") & (overall["robot2"] == "ur10-pose")]
    assert (best.iloc[0]["delta"], best.iloc[0]["a"], best.iloc[0]["roll"]) == (1.0, 1.0, 0.0)
    assert not both["omega"]["tied_overall"].isna().any()
