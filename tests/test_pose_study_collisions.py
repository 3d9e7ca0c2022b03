"""Collision-free pose fault-tolerance studies (README, "Collision-free studies"): a pose study with
[collisions] keeps its counts bit for bit beside the free ones, its free counts are
``api.solve_pose_failure``'s, and the site shows both."""

import json
from importlib import resources
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from coopws import api
from coopws.cli.main import main
from coopws.cli.view_verb import pose_study_grasp
from coopws.report.site import build_site
from coopws.study.pose_config import parse_pose_study
from coopws.study.pose_study import pose_study
from coopws.study.schema import FREE_COUNTS

from .support import TINY_POSE_STUDY, assert_precompute_refuses, study_toml

pytest.importorskip("pinocchio")

BOX = {"centre": [0.3, -0.3, 0.3], "size": [0.15, 0.3, 0.3], "yaw_deg": 20.0}
COLLISIONS = {"floor_z": -0.05, "obstacles": [BOX]}
TINY = {**TINY_POSE_STUDY, "name": "tiny-pose-free"}
TABLES = ("samples", "wcap", "wf", "omega", "optimum", "optimum_overall")


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """(with [collisions], without): the tiny pose study's dataset directories."""
    out = tmp_path_factory.mktemp("pose-collisions")
    free = pose_study(parse_pose_study({**TINY, "collisions": COLLISIONS}), out, quiet=True)
    plain = pose_study(parse_pose_study(TINY), out, quiet=True)
    return free, plain


def tables(directory) -> dict[str, pd.DataFrame]:
    return {name: pd.read_parquet(directory / f"{name}.parquet") for name in TABLES}


def test_the_counts_keep_their_values_beside_the_free_ones(pair):
    """Every table without its free columns and counts is the study's without [collisions], bit
    for bit, and that study has no trace of them."""
    free, plain = pair
    with_free, without = tables(free), tables(plain)
    for name, table in without.items():
        kept = with_free[name]
        if "count" in kept:
            kept = kept[~kept["count"].isin(FREE_COUNTS)]
        kept = kept[[c for c in kept.columns if "_free" not in c]]
        pd.testing.assert_frame_equal(kept.reset_index(drop=True), table, check_exact=True)
        assert not any("_free" in c for c in table.columns), name
    assert not any("free" in key for key in np.load(plain / "counts.npz").files)
    meta = json.loads((plain / "metadata.json").read_text())
    assert "collisions" not in meta and meta["assumptions"].endswith("(no collisions)")
    assert free.name != plain.name  # the table enters the digest


def test_the_stored_free_counts_are_the_apis(pair):
    free, _ = pair
    counts = np.load(free / "counts.npz")
    pick = np.flatnonzero(counts["m1"] > 0)[:6]
    poses = counts["poses"][pick]
    environment = dict(floor_z=COLLISIONS["floor_z"], obstacles=[api.Box(**BOX)])
    sol = api.solve_poses("ur5-pose", poses, seed=TINY["seed"], **environment)
    assert sol.free.m_free.tolist() == counts["m1_free"][pick].tolist()
    for h, helper in enumerate(TINY["robot2"]):
        for p, roll in enumerate(TINY["roll_deg"]):
            grasp = api.Grasp(0.5, 0.5, "3", 180.0, api.load_robot(helper), roll)
            pf = api.solve_pose_failure("ur5-pose", poses, grasp, TINY["seed"], **environment)
            assert pf.free.m_f_free.tolist() == counts["m_f_free"][pick, h, 0, 0, 0, 1, p].tolist()
            stored = counts["n_pairs_free"][pick, h, 0, 0, 0, 1, p]
            assert pf.free.n_pairs_free.tolist() == stored.tolist()
    # robot 2 alone at the samples (for W∩_free), in its own frame: at (0.5, 0, 0) turned by 180°,
    # the box's centre (0.3, -0.3, 0.3) is at (0.2, 0.3, 0.3) and its yaw 20° - 180°
    base = np.array([[-1.0, 0, 0, 0.5], [0, -1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    frames = np.tile(np.eye(4), (len(pick), 1, 1))
    frames[:, :3, 3], frames[:, :3, :3] = (
        poses[:, :3],
        Rotation.from_quat(poses[:, 3:], scalar_first=True).as_matrix(),
    )
    local = np.linalg.inv(base) @ frames
    box2 = api.Box((0.2, 0.3, 0.3), BOX["size"], -160.0)
    for h, helper in enumerate(TINY["robot2"]):
        sol2 = api.solve_poses(
            helper, local[:, :3, 3], local[:, :3, :3], TINY["seed"], floor_z=-0.05, obstacles=[box2]
        )
        assert sol2.free.m_free.tolist() == counts["m2_free"][pick, h, 0, 0].tolist()
    assert (counts["m_f_free"] <= counts["m_f"]).all()
    assert (counts["n_pairs_free"] <= counts["n_pairs"]).all()
    assert counts["n_pairs_free"].sum() > 0 and (counts["n_pairs_free"] < counts["n_pairs"]).any()
    assert (counts["m1_free"] < counts["m1"]).any() and (counts["m2_free"] <= counts["m2"]).all()


def test_the_free_measures_and_their_metadata(pair):
    free, _ = pair
    t, meta = tables(free), json.loads((free / "metadata.json").read_text())
    assert {"W1_free", "wcap_free", "W1_minus_wcap_free"} <= set(t["wcap"].columns)
    assert {"wf_free", "wf_pairs_free"} <= set(t["wf"].columns)
    assert set(t["optimum"]["count"]) == {"held", "pairs", "held_free", "pairs_free"}
    V = meta["volume"]
    m1_free = np.load(free / "counts.npz")["m1_free"].astype(float)
    assert t["wcap"]["W1_free"].iloc[0] == pytest.approx(V * m1_free.mean(), rel=1e-12)
    c = meta["collisions"]
    assert c["checked"] and c["floor_z"] == -0.05 and c["configurations_checked"] > 0
    assert "socket" in meta["assumptions"]


def test_the_site_shows_both_counts_per_roll(pair, tmp_path):
    free, _ = pair
    out = build_site([free], tmp_path / "site")
    w = tables(free)["wcap"].iloc[0]
    for roll in ("0", "90"):
        page = (out / f"tiny-pose-free-roll{roll}-collisions.html").read_text(encoding="utf-8")
        assert f"{w['W1_free']:.4g}" in page and "Ω* (m_f_free) ± SE" in page
        assert "last two bodies, the socket" in page
        omega = (out / f"tiny-pose-free-roll{roll}-omega.html").read_text(encoding="utf-8")
        assert omega.index("collision-free held configurations") < omega.index(
            "Counting held configurations"
        )  # the headline (free, the default) first
    measures = (out / "tiny-pose-free-pose-measures.html").read_text(encoding="utf-8")
    overall = measures[measures.index("The best socket over (ψ, δ, a, φ)") :]
    # the helpers ranked by each count's optimum over every roll, the headline (free) first
    assert 0 < overall.index("Ω* (m_f_free) ± SE") < overall.index("Ω* (m_f) ± SE")
    index = (out / "index.html").read_text()
    assert "tiny-pose-free-roll90-collisions.html" in index
    overview = index[index.index("Pose fault-tolerance studies") :]
    assert "<td>m_f_free</td>" in overview  # the headline count, free by default


def test_query_and_view_take_the_free_optimum_over_the_roll(pair, capsys):
    free, _ = pair
    overall = pd.read_parquet(free / "optimum_overall.parquet")
    assert set(overall["count"]) == {"held", "pairs", "held_free", "pairs_free"}
    assert main(["query", str(free), "--segment", "3", "--count", "held_free", "--json"]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    want = overall[(overall["count"] == "held_free") & (overall["segment"] == "3")]
    assert len(records) == len(want) == 2 * 3  # helpers × λ
    want = want.set_index(["robot2", "lam"])
    for r in records:
        w = want.loc[(r["robot2"], r["lam"])]
        assert [r[k] for k in ("omega", "roll", "helper_rank")] == [
            w["omega"],
            w["roll"],
            w["helper_rank"],
        ]
        assert len(r["grid"]) == 2 * 2 and len(r["tied"]) >= 1  # δ × φ
    # view --study opens the headline (free, the default) count's optimum
    args = dict(delta=None, a=None, roll=None, study=free, lam=0.0, segment="3", robot2=None)
    grasp, row = pose_study_grasp(SimpleNamespace(**args), api.load_robot("ur5-pose"))
    free_at0 = overall[(overall["count"] == "held_free") & (overall["lam"] == 0)]
    assert row["count"] == "held_free" and row["omega"] == free_at0["omega"].max()
    assert (grasp.delta, grasp.roll) == (row["delta"], row["roll"])


def test_a_bad_collision_table_exits_2_and_writes_nothing(tmp_path):
    text = study_toml(TINY) + "\n[collisions]\nfloor_z = nan\n"
    assert_precompute_refuses(tmp_path, text, "collisions.floor_z")


def test_an_arm_without_a_collision_model_is_noted_not_refused(tmp_path):
    # ur5-pose without its [visual] URDF: the same kinematics, no geometry
    text = resources.files("coopws.data.robots").joinpath("ur5-pose.toml").read_text()
    bare = text.split("[visual]")[0].replace('name = "ur5-pose"', 'name = "ur5-bare"')
    (tmp_path / "ur5-bare.toml").write_text(bare)
    config = {**TINY, "robot2": "ur5-bare.toml", "collisions": COLLISIONS}
    study = parse_pose_study(config, folder=tmp_path)
    assert study.checked_environment() is None
    assert any("no collision model: the counts are not checked" in n for n in study.notes)
