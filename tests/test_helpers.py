"""Helper arms compared: ``robot2`` a list is a study dimension. Each pair's post-failure counts
equal the closed-form composition (robot-1 IK → grasp → robot-2 IK, tests/oracle_pieper.py); every
table carries ``robot2``; ``query --robot2`` selects a helper; bad lists are refused in one line."""

import json

import numpy as np
import pytest

from coopws.errors import InputError
from coopws.study.chunks import compute_samples
from coopws.study.config import parse_study
from coopws.study.dataset import load_dataset
from coopws.study.run import precompute
from coopws.study.schema import TABLES

from . import oracle_pieper as oracle
from . import oracle_pieper_batch as pieper_batch
from .support import ORACLE_ARMS, PUMA_ARM, draw_points, run

HELPERS = {"puma3": PUMA_ARM, "ur5": ORACLE_ARMS["ur5"], "irb120": ORACLE_ARMS["irb120"]}
CONFIG = {
    "name": "helpers",
    "robot1": "puma3",
    "robot2": list(HELPERS),
    "samples": 64,
    "seed": 3,
    "box": [[-0.9, 0.9]] * 3,
    "delta": [0.5, 0.9],
    "a": [0.0, 0.4, 1.0],
    "segments": ["2", "3", "tool"],
    "lam": [0.0, "1/3", 1.0],
    "yaw2_deg": [180.0, 37.0],
    "chunk_size": 64,
    "maps": {
        "resolution": 5,
        "slices": ["z=0"],
        "cells": [
            {"delta": 0.7, "a": 0.5, "segment": "3"},
            {"delta": 0.6, "a": 1.0, "segment": "2", "robot2": "ur5"},
        ],
    },
}


@pytest.mark.slow
def test_each_pair_equals_the_closed_form_composition():
    """The study's arrays, helper by helper, against the oracle on 300 points (half of them reached
    by the PUMA): every (helper, ψ, δ, a, segment) cell; mismatches only where a flag (near a limit
    or singular set) explains them, and at most 1 in 10^3."""
    study = parse_study(CONFIG)
    points = draw_points(
        np.random.default_rng(8), PUMA_ARM, oracle.fk, [r[4:6] for r in PUMA_ARM["rows"]], 300, 3
    )
    out = compute_samples(study, points)
    assert out.m_f.shape == (300, 3, 2, 2, 3, 3)
    assert out.failed_f.sum() == 0 and out.failed2.sum() == 0
    index, cells = zip(*_cells(study))
    for h, name in enumerate(study.robot2):
        m_f, n_pairs, explained = pieper_batch.composed_counts(
            PUMA_ARM, HELPERS[name], cells, points
        )
        got_m_f = np.stack([out.m_f[(slice(None), h, *i)] for i in index], axis=1)
        got_pairs = np.stack([out.n_pairs[(slice(None), h, *i)] for i in index], axis=1)
        mismatched = (got_m_f != m_f) | (got_pairs != n_pairs)
        assert not (mismatched & ~explained).any(), (name, np.argwhere(mismatched & ~explained)[:5])
        assert mismatched.sum() <= 1e-3 * mismatched.size, name
        assert (m_f > 0).sum() > 100, name  # every helper holds something: not zeros against zeros


def _cells(study):
    """Each (ψ, δ, a, segment) cell's index in the study's arrays and its (segment, a, δ, ψ)."""
    for y, yaw in enumerate(study.yaw2_deg):
        for d, delta in enumerate(study.delta):
            for k, a in enumerate(study.a):
                for g, seg in enumerate(study.segments):
                    yield (y, d, k, g), (seg, a, delta, yaw)


@pytest.fixture(scope="module")
def helpers_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("helpers")
    return precompute(parse_study(CONFIG), out, quiet=True)


def test_every_table_has_robot2_and_each_helper_its_rows(helpers_dataset):
    ds = load_dataset(helpers_dataset)
    meta, tables = ds.meta, ds.tables
    for name in TABLES:
        assert "robot2" in tables[name].columns, name
    assert set(tables["samples"]["robot2"]) == {""} and set(tables["convergence"]["robot2"]) == {""}
    for name in ("wcap", "wf", "omega", "optimum"):
        assert list(dict.fromkeys(tables[name]["robot2"])) == list(HELPERS), name
    assert len(tables["wf"]) == 3 * 2 * 2 * 3 * 3
    maps = tables["maps"]
    cells = maps[maps["kind"] == "wf"].drop_duplicates("cell")
    # a cell without robot2 is drawn for every helper, one naming its helper only for that one
    assert cells[["robot2", "segment"]].values.tolist() == [
        ["puma3", "3"],
        ["ur5", "3"],
        ["irb120", "3"],
        ["ur5", "2"],
    ]
    assert set(maps[maps["kind"] == "W1"]["robot2"]) == {""}
    # ranks 1..3 in every (count, λ, segment); the best helper has the largest optimum
    for _, group in tables["optimum"].groupby(["count", "lam", "segment"]):
        assert sorted(group["helper_rank"]) == [1, 2, 3]
        assert group.loc[group["helper_rank"].idxmin(), "omega"] == group["omega"].max()
        assert group[group["helper_rank"] == 1]["helper_tied"].all()
    assert [r["name"] for r in meta["robots"]["robot2"]] == ["puma3", "ur5", "irb120"]


def test_one_helper_of_a_list_equals_the_study_of_that_helper_alone(helpers_dataset, tmp_path):
    """robot2 = [puma3, ur5, irb120] gives, for ur5, the same tables as robot2 = ur5."""
    tables = load_dataset(helpers_dataset).tables
    alone = dict(CONFIG, robot2="ur5", maps={"resolution": 5, "slices": []})
    single = load_dataset(precompute(parse_study(alone), tmp_path, quiet=True)).tables
    for name, keys in (("wf", ["yaw2", "delta", "a", "segment"]), ("wcap", ["yaw2", "delta"])):
        ours = tables[name][tables[name]["robot2"] == "ur5"].reset_index(drop=True)
        theirs = single[name].reset_index(drop=True)
        assert ours[keys].equals(theirs[keys])
        cols = [c for c in theirs.columns if c not in keys + ["robot2", "infeasible"]]
        np.testing.assert_array_equal(ours[cols].to_numpy(float), theirs[cols].to_numpy(float))
        assert ours["infeasible"].equals(theirs["infeasible"])  # the reasons are text
    omega = tables["omega"][tables["omega"]["robot2"] == "ur5"].reset_index(drop=True)
    np.testing.assert_array_equal(omega["omega"], single["omega"]["omega"])


def test_query_robot2_selects_and_ranks(helpers_dataset):
    lines = [
        json.loads(x)
        for x in run(
            "query", helpers_dataset, "--segment", "3", "--lam", "0", "--json"
        ).stdout.splitlines()
    ]
    assert [x["helper_rank"] for x in lines] == [1, 2, 3]
    assert {x["robot2"] for x in lines} == set(HELPERS)
    one = [
        json.loads(x)
        for x in run("query", helpers_dataset, "--robot2", "ur5", "--json").stdout.splitlines()
    ]
    assert one and {x["robot2"] for x in one} == {"ur5"} and len(one) == 3 * 3  # segments × λ
    text = run(
        "query", helpers_dataset, "--robot2", "irb120", "--segment", "2", "--lam", "1/3"
    ).stdout
    assert "robot 2 irb120 (helper rank" in text
    bad = run("query", helpers_dataset, "--robot2", "ur10", check=False)
    assert bad.returncode == 2 and "--robot2" in bad.stderr and "'ur10'" in bad.stderr
    assert "puma3, ur5, irb120" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize(
    "robot2, needle",
    [
        (["ur5", "ur5"], ["robot2[2]", "'ur5'", "repeats"]),
        (["ur5", "nosuch"], ["robot2[2]", "'nosuch'"]),
        (["ur5", "planar2"], ["robot2[2]", "'planar2'", "2D"]),
        ([], ["robot2", "at least one"]),
        (["ur5", 3], ["robot2[2]", "3"]),
    ],
)
def test_bad_robot2_lists_are_refused_in_one_line(robot2, needle, tmp_path):
    config = dict(CONFIG, robot2=robot2)
    with pytest.raises(InputError) as info:
        parse_study(config, "s.toml")
    message = str(info.value)
    assert all(n in message for n in needle), message
    assert "\n" not in message


def test_a_cell_naming_an_arm_not_in_robot2_is_refused():
    config = dict(
        CONFIG,
        maps={
            "resolution": 5,
            "cells": [{"delta": 0.6, "a": 1.0, "segment": "2", "robot2": "ur10"}],
        },
    )
    with pytest.raises(InputError, match=r"maps.cells\[1\].robot2.*puma3, ur5, irb120.*'ur10'"):
        parse_study(config)


def test_bad_robot2_list_from_the_cli_writes_nothing(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(
        'name = "s"\nrobot1 = "puma3"\nrobot2 = ["ur5", "ur5"]\n'
        "samples = 10\ndelta = [0.5]\na = [0.5]\n"
        "lam = [0.5]\n"
    )
    proc = run("precompute", study, "--out", tmp_path / "out", check=False)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "robot2[2]" in proc.stderr
    assert not (tmp_path / "out").exists()
