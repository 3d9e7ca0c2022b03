"""Collision-free studies (README, "Collision-free studies"): the [collisions] table, the free
counts beside the counts (which keep their values), their agreement with the API, Ω on the free
counts from the stored per-sample counts, an arm without a collision model, and the site."""

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopws import api
from coopws.counts.measures import estimate
from coopws.errors import InputError
from coopws.report.site import build_site
from coopws.study.chunks import stack
from coopws.study.config import parse_study, sample_points
from coopws.study.dataset import load_dataset
from coopws.study.run import _load, precompute
from coopws.study.schema import FREE_COUNTS

from .support import SMALL, assert_precompute_refuses, run, study_toml

pytest.importorskip("pinocchio")
ROOT = Path(__file__).resolve().parents[1]

BOX = {"centre": [0.25, 0.1, 0.3], "size": [0.2, 0.4, 0.3], "yaw_deg": 15.0}
COLLISIONS = {"floor_z": 0.0, "obstacles": [BOX]}
TINY = {
    "name": "tinyfree",
    "robot1": "ur5",
    "samples": 40,
    "seed": 2,
    "delta": [0.7],
    "a": [0.5, 1.0],
    "segments": ["3"],
    "lam": [0.0, "1/3", 1.0],
    # z = -0.2 lies under the floor: robot 1 reaches it, every configuration collides there
    "maps": {
        "resolution": 5,
        "slices": ["z=-0.2", "z=0.3"],
        "cells": [{"delta": 0.7, "a": 0.5, "segment": "3"}],
    },
}


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """The tiny UR5 study with its floor and box, and the same study without [collisions]."""
    out = tmp_path_factory.mktemp("collisions")
    free = precompute(parse_study({**TINY, "collisions": COLLISIONS}), out, quiet=True)
    plain = precompute(parse_study(TINY), out, quiet=True)
    return load_dataset(free), load_dataset(plain)


@pytest.mark.parametrize(
    "collisions, needle",
    [
        ("yes", "collisions: must be a table"),
        ({"floor": 0.0}, "collisions.floor"),
        ({"floor_z": "low"}, "collisions.floor_z"),
        ({"floor_z": float("nan")}, "collisions.floor_z"),
        ({"enabled": 1}, "collisions.enabled"),
        ({"headline": "most"}, "collisions.headline"),
        ({"obstacles": {"centre": [0, 0, 0]}}, "collisions.obstacles"),
        ({"obstacles": [{"size": [1, 1, 1]}]}, "collisions.obstacles[1].centre"),
        ({"obstacles": [{**BOX, "size": [0.1, 0.0, 0.2]}]}, "collisions.obstacles[1].size"),
        ({"obstacles": [{**BOX, "centre": [0.0, 0.0]}]}, "collisions.obstacles[1].centre"),
        ({"obstacles": [BOX, {**BOX, "yaw_deg": "x"}]}, "collisions.obstacles[2].yaw_deg"),
        ({"obstacles": [{**BOX, "colour": "red"}]}, "collisions.obstacles[1].colour"),
    ],
)
def test_bad_collision_tables_give_one_line_errors(collisions, needle):
    with pytest.raises(InputError) as err:
        parse_study({**TINY, "collisions": collisions}, "bad.toml")
    assert f"bad.toml: {needle}" in str(err.value) and "\n" not in str(err.value)


def test_a_bad_collision_table_exits_2_and_writes_nothing(tmp_path):
    text = study_toml(SMALL) + '\n[collisions]\nheadline = "most"\n'
    assert_precompute_refuses(tmp_path, text, "collisions.headline")


def test_the_digest_follows_the_collision_table():
    plain = parse_study(TINY)
    digests = {
        parse_study({**TINY, "collisions": c}).digest
        for c in (COLLISIONS, {"floor_z": 0.0}, {"floor_z": 0.1}, {**COLLISIONS, "headline": "all"})
    }
    assert len(digests) == 4 and plain.digest not in digests
    # enabled = false is the study without the table, to the digest
    assert parse_study({**TINY, "collisions": {"enabled": False, **COLLISIONS}}).digest == (
        plain.digest
    )
    assert "collisions" not in plain.content()


def test_the_counts_keep_their_values_beside_the_free_ones(pair):
    """Every table without its collision-free columns and counts is the study's without
    [collisions], bit for bit (the collisions code path off)."""
    free, plain = pair
    for name, table in plain.tables.items():
        with_free = free.tables[name]
        if "count" in with_free:
            with_free = with_free[~with_free["count"].isin(FREE_COUNTS)]
        kept = with_free[[c for c in with_free.columns if "_free" not in c]]
        pd.testing.assert_frame_equal(kept.reset_index(drop=True), table, check_exact=True)
        assert not any("_free" in c for c in table.columns), name
    assert "collisions" not in plain.meta


def test_free_counts_never_exceed_the_counts(pair):
    free, _ = pair
    s, wf, maps = free.tables["samples"], free.tables["wf"], free.tables["maps"]
    assert (s["m1_free"] <= s["m1"]).all() and (s["m1_free"] < s["m1"]).any()
    assert (wf["wf_free"] <= wf["wf"]).all() and (wf["wf_pairs_free"] <= wf["wf_pairs"]).all()
    cells = maps[maps["kind"] == "wf"]
    assert (cells["m_f_free"] <= cells["m_f"]).all() and (maps["m1_free"] <= maps["m1"]).all()
    under = maps[(maps["plane"] == "z=-0.2") & (maps["m1"] > 0)]
    assert len(under) and (under["m1_free"] == 0).all()  # under the floor: every one collides


def test_the_stored_free_counts_are_the_apis(pair):
    free, _ = pair
    study = parse_study({**TINY, "collisions": COLLISIONS})
    points, _ = sample_points(study)
    data = stack("samples", _load(free.path, "samples"))
    pick = np.flatnonzero(data["m1"] > 0)[:12]
    environment = dict(collisions=True, floor_z=0.0, obstacles=[api.Box(**BOX)])
    ik = api.solve_points("ur5", points[pick], seed=study.seed, **environment)
    assert ik.free.m_free.tolist() == data["m1_free"][pick].tolist()
    for k, a in enumerate(study.a):
        grasp = api.Grasp(delta=0.7, a=a, segment="3")
        pf = api.solve_post_failure("ur5", points[pick], grasp, seed=study.seed, **environment)
        assert pf.free.m_f_free.tolist() == data["m_f_free"][pick, 0, 0, 0, k, 0].tolist()
        assert pf.free.n_pairs_free.tolist() == data["n_pairs_free"][pick, 0, 0, 0, k, 0].tolist()
    assert data["n_pairs_free"].sum() > 0 and (data["n_pairs_free"] < data["n_pairs"]).any()
    # robot 2 alone at the samples (for W∩_free), in its own frame: at (0.7, 0, 0) turned by 180°,
    # the box's centre (0.25, 0.1, 0.3) is at (0.45, -0.1, 0.3) and its yaw 15° - 180°
    local = np.array([0.7, 0.0, 0.0]) - points[pick] * [1.0, 1.0, -1.0]
    box2 = api.Box((0.45, -0.1, 0.3), BOX["size"], -165.0)
    ik2 = api.solve_points("ur5", local, seed=study.seed, floor_z=0.0, obstacles=[box2])
    assert ik2.free.m_free.tolist() == data["m2_free"][pick, 0, 0, 0].tolist()


def test_omega_on_free_counts_from_the_stored_samples(pair):
    free, _ = pair
    data = stack("samples", _load(free.path, "samples"))
    m1 = data["m1_free"].astype(np.int64)
    m2 = data["m2_free"][:, 0, 0, 0].astype(np.int64)
    gap = m1 - np.where((m1 > 0) & (m2 > 0), m1, 0)  # m1_free outside W∩_free
    lam, k = 1 / 3, 1  # the cell a = 1.0
    integrand = (1 - lam) * data["m_f_free"][:, 0, 0, 0, k, 0] + lam * gap
    value, se = estimate(integrand, free.meta["volume"])
    omega = free.tables["omega"]
    row = omega[
        (omega["count"] == "held_free") & np.isclose(omega["lam"], lam) & (omega["a"] == 1.0)
    ].iloc[0]
    assert row["omega"] == pytest.approx(float(value), rel=1e-12)
    assert row["omega_se"] == pytest.approx(float(se), rel=1e-12)


def test_without_self_collisions_in_an_empty_world_m1_free_is_m1(tmp_path):
    """A planar arm of two capsules (consecutive bodies: no pair of its own counts) in no floor
    and no box: every configuration of robot 1 is free, while the two arms may still touch."""
    arm = (ROOT / "coopws" / "data" / "robots" / "planar2.toml").read_text()
    (tmp_path / "capsules.toml").write_text(
        arm.replace('name = "planar2"', 'name = "capsules"') + "\n[collision]\nradius = 0.05\n"
    )
    config = {**SMALL, "robot1": "capsules.toml", "samples": 300, "maps": {"resolution": 2}}
    study = parse_study({**config, "collisions": {}}, folder=tmp_path)
    ds = load_dataset(precompute(study, tmp_path / "out", quiet=True))
    s, wcap, wf = ds.tables["samples"], ds.tables["wcap"], ds.tables["wf"]
    assert (s["m1"] > 0).any() and (s["m1_free"] == s["m1"]).all()
    assert (wcap["W1_free"] == wcap["W1"]).all()
    assert (wf["wf_free"] <= wf["wf"]).all() and (wf["wf_free"] < wf["wf"]).any()


def test_an_arm_without_a_collision_model_is_noted_not_refused(tmp_path):
    config = {**SMALL, "samples": 40, "collisions": COLLISIONS, "maps": {"resolution": 2}}
    study = parse_study(config)
    assert study.checked_environment() is None
    assert any("no collision model: the counts are not checked" in n for n in study.notes)
    ds = load_dataset(precompute(study, tmp_path, quiet=True))
    assert ds.meta["collisions"]["checked"] is False
    assert "m1_free" not in ds.tables["samples"]
    out = build_site([ds.path], tmp_path / "site")
    page = _text(out / "tiny-collisions.html")
    assert "No collision model: the counts are not checked." in page


def test_the_site_shows_both_counts(pair, tmp_path):
    free, _ = pair
    out = build_site([free.path], tmp_path / "site")
    page = _text(out / "tinyfree-collisions.html")
    w = free.tables["wcap"].iloc[0]
    assert f"{w['W1']:.4g}" in page and f"{w['W1_free']:.4g}" in page
    assert "Ω* (m_f) ± SE" in page and "Ω* (m_f_free) ± SE" in page and "moved" in page
    assert "convex hull" in page and "except at the grasp contact" in page and "z ≤ 0 m" in page
    maps = (out / "tinyfree-maps.html").read_text(encoding="utf-8")
    assert '"name":"reachable, but every configuration collides"' in maps
    omega = _text(out / "tinyfree-omega.html")
    assert omega.index("collision-free held configurations") < omega.index(
        "Counting held configurations"
    )  # the headline (free, the default) first
    nav = json.dumps(_text(out / "index.html"))
    assert "tinyfree: collisions" in nav


def _text(path) -> str:
    """A page's text without its markup and plot specs."""
    html = path.read_text(encoding="utf-8")
    html = re.sub(r"<script.*?</script>", "", html, flags=re.S)
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html)).replace("&lt;", "<")


def test_query_answers_on_either_count(pair):
    free, plain = pair
    out = run("query", free.path, "--segment", "3", "--lam", "1/3", "--count", "held_free")
    assert "count held_free" in out.stdout
    refused = run("query", plain.path, "--count", "held_free", check=False)
    assert refused.returncode == 2 and "--count" in refused.stderr
