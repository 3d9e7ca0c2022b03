import json
import logging
import os
import shutil
import signal
import subprocess
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopws import api
from coopws.counts.measures import OmegaCells, estimate
from coopws.errors import InputError
from coopws.model.robot_files import load_robot
from coopws.report import paper
from coopws.study.config import code_digest, parse_study, sample_points
from coopws.study.dataset import load_dataset
from coopws.study.run import precompute

from . import oracles
from .support import COOPWS, KILL_BEFORE_RENAME, SMALL, assert_same_dataset, study_toml

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_study_configs_parse():
    for path in sorted((ROOT / "precompute").glob("*.toml")):
        study = parse_study(__import__("tomllib").loads(path.read_text()), path.name)
        assert study.samples >= 10_000 and len(study.delta) == 16 and len(study.a) == 16
    planar = parse_study(
        __import__("tomllib").loads((ROOT / "precompute" / "planar2.toml").read_text())
    )
    np.testing.assert_allclose(
        [planar.delta[i] for i in (1, 6, 11)], [0.276, 1.606, 2.936], atol=1e-12
    )
    np.testing.assert_allclose([planar.a[i] for i in (1, 6, 11)], [0.076, 0.406, 0.736], atol=1e-12)


def test_sobol_rounds_up_and_says_so():
    study = parse_study({**SMALL, "sampler": "sobol", "replicates": 4, "samples": 1000})
    assert study.samples == 1024 and any("rounded up" in n for n in study.notes)
    points, replicate = sample_points(study)
    assert points.shape == (1024, 2) and np.bincount(replicate).tolist() == [256] * 4


@pytest.mark.parametrize(
    "asked, replicates, samples",
    [(1025, 4, 2048), (1024, 4, 1024), (25, 3, 48), (24, 3, 24), (3, 2, 4), (2, 2, 2)],
)
def test_sobol_rounds_up_never_down(asked, replicates, samples):
    """README, "Study-config reference": Sobol rounds N up to R × a power of 2, the least one
    holding at least N samples (1025 / 4 = 256.25 per replicate: 512, not 256)."""
    study = parse_study({**SMALL, "sampler": "sobol", "replicates": replicates, "samples": asked})
    assert study.samples == samples >= asked
    assert any("rounded up" in n for n in study.notes) == (samples != asked)
    _, replicate = sample_points(study)
    assert np.bincount(replicate).tolist() == [samples // replicates] * replicates


@pytest.mark.parametrize(
    "change, needle",
    [
        ({"delta": []}, "delta"),
        ({"a": {"start": 0, "stop": 1, "num": 0}}, "a.num"),
        ({"box": [[-1, 1], [-1, 1]]}, "does not hold the workspace"),
        ({"segments": ["3"]}, "segments"),
        ({"colour": "red"}, "colour"),
        ({"sampler": "lhs"}, "sampler"),
        ({"samples": "many"}, "samples"),
        ({"robot1": "nosuch"}, "robot"),
        ({"lam": [0.5, "half"]}, "lam"),
        ({"replicates": 4}, "replicates"),
        ({"robot2": "puma3"}, "robot2"),
        ({"box": [[-1.4, 2], [-2, 2]]}, "does not hold the workspace"),
        ({"maps": {"cells": 5}}, "maps.cells"),
        ({"maps": {"slices": 5}}, "maps.slices"),
    ],
)
def test_bad_study_configs_give_one_line_errors(change, needle):
    with pytest.raises(InputError) as err:
        parse_study({**SMALL, **change}, "bad.toml")
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_the_dataset_name_follows_the_numerics_code(tmp_path):
    """Changed numerics give a dataset another name; a changed docstring or comment does not."""
    package = Path(__file__).resolve().parent.parent / "coopws"
    for name in ("docs", "code"):
        shutil.copytree(package, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    source = (package / "counts" / "multiplicity.py").read_text()
    assert "REAL_TOL = 1e-8" in source
    (tmp_path / "docs" / "counts" / "multiplicity.py").write_text(
        source.replace('"""From endpoints', '"""Edited: from endpoints').replace(
            "REAL_TOL = 1e-8", "REAL_TOL = 1e-8  # edited"
        )
    )
    (tmp_path / "code" / "counts" / "multiplicity.py").write_text(
        source.replace("REAL_TOL = 1e-8", "REAL_TOL = 1e-9")
    )
    assert code_digest(tmp_path / "docs") == code_digest(package) != code_digest(tmp_path / "code")
    assert parse_study(SMALL).content()["numerics"]["code"] == code_digest(package)


def test_the_sampling_volume_is_the_boxs_product_of_edges():
    """|S| in |W| = |S|·mean m: the box's area (planar) or volume (spatial), m² or m³."""
    assert parse_study(SMALL).volume == pytest.approx(16.0, rel=1e-15)
    box = [[-1.0, 1.2], [-1.1, 1.0], [-0.9, 1.3]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        study = parse_study({**SMALL, "robot1": "puma3", "box": box, "segments": ["2"], "maps": {}})
    assert study.volume == pytest.approx(2.2 * 2.1 * 2.2, rel=1e-14)


def test_the_workspace_check_respects_joint_limits():
    """planar2 within ±120° reaches x in [-1.5, 2] only: a box from x = -1.6 contains its
    workspace."""
    study = parse_study({**SMALL, "box": [[-1.6, 2], [-2, 2]]})
    assert study.box == ((-1.6, 2.0), (-2.0, 2.0))
    lo, hi = load_robot("planar2").fk_bounds()[0]
    assert -1.51 < lo < -1.49 and hi > 1.999


def test_precompute_cli_bad_input(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [\n")
    proc = subprocess.run([COOPWS, "precompute", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "bad.toml" in proc.stderr
    bad.write_bytes(b'name = "caf\xe9"\n')  # Latin-1, not UTF-8
    proc = subprocess.run([COOPWS, "precompute", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "UTF-8" in proc.stderr
    good = tmp_path / "good.toml"
    good.write_text(study_toml(SMALL))
    blocker = tmp_path / "file"
    blocker.write_text("")
    proc = subprocess.run(
        [COOPWS, "precompute", str(good), "--out", str(blocker / "sub")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "--out" in proc.stderr and proc.stderr.count("\n") == 1
    out = tmp_path / "out"
    proc = subprocess.run(
        [COOPWS, "precompute", str(good), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "--scheduler" in proc.stderr and proc.stderr.count("\n") == 1
    assert not out.exists()  # nothing half-written, not even the directory


def test_a_scheduler_address_nothing_listens_at_is_refused_before_the_client_waits(monkeypatch):
    import socket

    import dask.distributed

    from coopws.study import run

    with socket.socket() as probe:  # a port just freed: nothing listens there
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    clients = []
    monkeypatch.setattr(dask.distributed, "Client", lambda *a, **k: clients.append(a))
    monkeypatch.setattr(logging.getLogger("distributed"), "handlers", [])  # connect quiets them
    with pytest.raises(InputError, match="--scheduler.*ConnectionRefusedError"):
        run.connect(f"tcp://127.0.0.1:{port}", None)
    with pytest.raises(InputError, match="missing port number"):
        run.connect("tcp://127.0.0.1", None)
    assert clients == []  # the client, which retries for its timeout, never started
    with socket.socket() as listening:
        listening.bind(("127.0.0.1", 0))
        listening.listen()
        address = f"tcp://127.0.0.1:{listening.getsockname()[1]}"
        run.connect(address, None)
    assert clients == [(address,)]


def _omega_by_samples(lam, wf, gap, volume, replicate):
    """The oracle: Ω_λ formed per sample, its estimates and ties by numpy's mean and std
    directly."""
    n, rows, per_row = wf.shape
    omega = (1 - lam) * wf.reshape(n, -1) + lam * np.repeat(gap, per_row, axis=1)
    if replicate is not None:
        omega = np.stack([omega[replicate == r].mean(axis=0) for r in np.unique(replicate)])
    k = omega.shape[0]
    value, se = volume * omega.mean(axis=0), volume * omega.std(axis=0, ddof=1) / np.sqrt(k)
    best = int(np.argmax(value))
    diff = omega[:, best : best + 1] - omega
    diff_value, diff_se = volume * diff.mean(axis=0), volume * diff.std(axis=0, ddof=1) / np.sqrt(k)
    tied = diff_value <= 2 * diff_se
    tied[best] = True
    return value, se, best, tied, diff_se


@pytest.mark.parametrize("sobol", [False, True])
def test_omega_from_sums_is_omega_from_samples(sobol):
    """Ω_λ's estimates from OmegaCells' sums equal those of the per-sample Ω, for MC and Sobol, with
    cells that are identical (tied, difference exactly 0), constant, close to the best and far from
    it."""
    rng = np.random.default_rng(4)
    n, rows, per_row = 6000, 3, 5
    m1 = rng.integers(0, 5, n)
    wf = np.minimum(m1[:, None, None], rng.integers(0, 5, (n, rows, per_row)))
    wf[:, 1, 2] = wf[:, 1, 1]  # identical cells
    wf[:, 2, 0] = 0  # a cell that holds nothing (a = 0 on the failed joint's axis)
    wf[:, 0, 3] = np.maximum(wf[:, 0, 4] - (rng.random(n) < 0.02), 0)  # close to its neighbour
    gap = m1[:, None] * (rng.random((n, rows)) < 0.3)
    replicate = np.repeat(np.arange(8), n // 8) if sobol else None
    cells = OmegaCells(wf, gap, 16.0, replicate)
    for lam in (0.0, 1 / 3, 0.5, 1.0):
        value, se, best, tied, diff_se = cells.optimum(lam)
        want = _omega_by_samples(lam, wf, gap, 16.0, replicate)
        np.testing.assert_allclose(value, want[0], rtol=1e-12)
        np.testing.assert_allclose(se, want[1], rtol=1e-9)
        assert best == want[2]
        np.testing.assert_array_equal(tied, want[3])
        np.testing.assert_allclose(diff_se, want[4], rtol=1e-7, atol=1e-12 * se.max())
        assert tied[7] == tied[6] and (diff_se[7] == 0) == (best in (6, 7))  # the identical pair
    v, s = estimate(m1, 16.0)
    assert abs(v - 16 * m1.mean()) < 1e-12 and abs(s - 16 * m1.std(ddof=1) / np.sqrt(n)) < 1e-12


# 24 sample chunks and 3 map chunks: a run is seen part-way through by polling, never by a timer
RESUMABLE = {**SMALL, "name": "resumable", "chunk_size": 50}


@pytest.fixture(scope="module")
def resumable(tmp_path_factory):
    """The study's config file and its uninterrupted dataset."""
    tmp = tmp_path_factory.mktemp("resumable")
    config = tmp / "resumable.toml"
    config.write_text(study_toml(RESUMABLE))
    return config, precompute(parse_study(RESUMABLE), tmp / "reference", quiet=True)


def _finished_chunks(directory: Path) -> list[Path]:
    return sorted((directory / "chunks").glob("*.npz")) if (directory / "chunks").is_dir() else []


def _rerun_reuses(config: Path, out: Path, reference: Path, finished: dict) -> None:
    """A rerun says on stderr and in metadata.json that it reused ``finished``, leaves those files
    as they were, and ends with the uninterrupted run's dataset."""
    rerun = subprocess.run(
        [COOPWS, "precompute", str(config), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        check=True,
    )
    total = len(_finished_chunks(reference))
    assert f"reused {len(finished)} of {total} finished chunks" in rerun.stderr
    meta = json.loads((out / reference.name / "metadata.json").read_text())
    assert meta["run"] == {"chunks": total, "chunks_reused": len(finished)}
    for path, (data, mtime) in finished.items():
        assert path.read_bytes() == data and path.stat().st_mtime_ns == mtime, path
    assert_same_dataset(reference, out / reference.name)


def test_resume_after_kill_reuses_the_finished_chunks(tmp_path, resumable):
    config, reference = resumable
    out = tmp_path / "killed"
    directory = out / reference.name
    proc = subprocess.Popen(
        [COOPWS, "precompute", str(config), "--out", str(out), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while len(_finished_chunks(directory)) < 2:
        assert proc.poll() is None, "the run ended before two chunks were seen"
        assert time.time() < deadline, "no two finished chunks within 300 s"
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (directory / "metadata.json").exists()
    finished = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in _finished_chunks(directory)}
    assert 2 <= len(finished) < len(_finished_chunks(reference))
    _rerun_reuses(config, out, reference, finished)


# Injected into the precompute subprocess from the test side (a sitecustomize on PYTHONPATH): the
# process kills itself when a chunk's temporary file is complete and about to be renamed.
def test_kill_between_temporary_write_and_rename_leaves_nothing_finished(tmp_path, resumable):
    """A fault injected by the test kills the run after the third chunk's temporary file is
    complete, before its rename: two chunks are finished, the third exists only as a temporary file,
    and a rerun reads just the two."""
    config, reference = resumable
    out = tmp_path / "torn"
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(KILL_BEFORE_RENAME.format(n=3))
    path = os.pathsep.join(p for p in (str(hook), os.environ.get("PYTHONPATH", "")) if p)
    proc = subprocess.run(
        [COOPWS, "precompute", str(config), "--out", str(out), "--quiet"],
        capture_output=True,
        env={**os.environ, "PYTHONPATH": path},
    )
    assert proc.returncode == -signal.SIGKILL
    chunks = out / reference.name / "chunks"
    assert [p.name for p in _finished_chunks(out / reference.name)] == [
        "samples_00000.npz",
        "samples_00001.npz",
    ]
    assert [p.name.split(".tmp")[0] for p in chunks.glob(".*.tmp*")] == [".samples_00002.npz"]
    finished = {
        p: (p.read_bytes(), p.stat().st_mtime_ns) for p in _finished_chunks(out / reference.name)
    }
    _rerun_reuses(config, out, reference, finished)
    assert not list(chunks.glob(".*.tmp*"))  # the rerun removed the torn temporary file


@pytest.mark.slow
def test_dask_local_cluster_equals_serial(tmp_path):
    study = parse_study({**SMALL, "samples": 600})
    serial = precompute(study, tmp_path / "serial", quiet=True)
    dask = precompute(study, tmp_path / "dask", workers=2, scheduler="local", quiet=True)
    assert_same_dataset(serial, dask)


def test_query_answers_from_dataset(tmp_path):
    directory = precompute(parse_study(SMALL), tmp_path, quiet=True)
    proc = subprocess.run(
        [
            COOPWS,
            "query",
            str(directory),
            "--lam",
            "0.3333333333333333",
            "--segment",
            "2",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    record = json.loads(proc.stdout.splitlines()[0])
    text = subprocess.run(
        [COOPWS, "query", str(directory), "--lam", "1/3", "--segment", "2"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert (
        f"δ* = {record['delta']:.4g}, a* = {record['a']:.4g}" in text
        and f"Ω = {record['omega']:.4f}" in text
    )
    assert len([line for line in text.splitlines() if line.startswith("δ=")]) == 3  # the 3 x 3 grid
    ds = load_dataset(directory)
    meta, tables = ds.meta, ds.tables
    maps, failed = tables["maps"], meta["failed_paths"]
    assert failed["maps_robot1"] == maps.loc[maps["kind"] == "W1", "failed_paths"].sum()
    per_cell = maps[maps["kind"] == "wf"].groupby("cell")["failed_paths"].sum()
    assert (per_cell >= failed["maps_robot1"]).all() and per_cell.sum() == len(per_cell) * failed[
        "maps_robot1"
    ] + failed["maps_robot2"]
    opt = tables["optimum"]
    row = opt[
        (opt["count"] == "held") & (opt["segment"] == "2") & np.isclose(opt["lam"], 1 / 3)
    ].iloc[0]
    assert (record["delta"], record["a"], record["omega"]) == (row["delta"], row["a"], row["omega"])
    assert len(record["grid"]) == 9
    bad = subprocess.run(
        [COOPWS, "query", str(directory), "--lam", "0.5"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "--lam" in bad.stderr


def test_measure_cli_matches_direct_computation():
    proc = subprocess.run(
        [
            COOPWS,
            "measure",
            "planar2",
            "--samples",
            "4000",
            "--seed",
            "2",
            "--delta",
            "1.606",
            "--a",
            "0.406",
            "--segment",
            "2",
            "--lam",
            "0.5",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    record = json.loads(proc.stdout)
    assert set(record) >= {
        "W1",
        "wcap",
        "wcap_area",
        "wcap_min",
        "wf",
        "wf_pairs",
        "omega",
        "samples",
        "box",
        "failed_paths",
    }
    study = parse_study({**SMALL, "samples": 4000, "seed": 2, "box": [[-2.0, 2.0], [-2.0, 2.0]]})
    points, _ = sample_points(study)
    m1 = api.solve_points("planar2", points).counts.m
    assert record["W1"]["value"] == pytest.approx(16 * m1.mean(), abs=1e-12)
    pf = api.solve_post_failure("planar2", points, api.Grasp(1.606, 0.406, "2"))
    assert record["wf"]["value"] == pytest.approx(16 * pf.m_f.mean(), abs=1e-12)
    expected = 0.5 * record["wf"]["value"] + 0.5 * (record["W1"]["value"] - record["wcap"]["value"])
    assert record["omega"]["value"] == pytest.approx(expected, abs=1e-9)


def test_planar_W1_is_4pi_at_a_million_samples():
    points = np.random.default_rng(99).uniform(-2, 2, (1_000_000, 2))
    m1 = api.solve_points("planar2", points).counts.m
    value, se = estimate(m1, 16.0)
    assert abs(value - 4 * np.pi) < 3 * se, (value, se)


def _puma_exact_W1(n=120):
    """∫ |det J(q)| over the joint box (area formula: counts every configuration once)."""
    puma = load_robot("puma3")
    lim = puma.limits_rad
    axes = [lo + (np.arange(n) + 0.5) * (hi - lo) / n for lo, hi in lim]
    Q = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    h = 1e-6
    J = np.stack([(puma.fk(Q + h * e) - puma.fk(Q - h * e)) / (2 * h) for e in np.eye(3)], axis=-1)
    return np.abs(np.linalg.det(J)).mean() * np.prod(lim[:, 1] - lim[:, 0])


def test_puma_W1_matches_the_jacobian_integral():
    exact = _puma_exact_W1()
    assert exact == pytest.approx(7.0819, abs=2e-3)
    points = np.random.default_rng(7).uniform(-0.9, 0.9, (200_000, 3))
    value, se = estimate(api.solve_points("puma3", points).counts.m, 1.8**3)
    assert abs(value - exact) < 3 * se, (value, se, exact)


def test_area_formula_w1_against_closed_forms():
    """Robot.w1_exact: 4π for the planar arm (∫∫ |sin q2| over ±120°²), and the PUMA's value from
    this file's own finite-difference integral."""
    assert load_robot("planar2").w1_exact() == pytest.approx(4 * np.pi, rel=1e-5)
    assert load_robot("puma3").w1_exact() == pytest.approx(_puma_exact_W1(), rel=2e-4)


@pytest.mark.slow
def test_area_formula_w1_equals_the_homotopy_count_on_a_general_arm():
    """A random 3R arm (twists off 90°, a range wider than 360°): the area formula and the Monte
    Carlo estimate of ∫ m1 from the homotopy counts agree within 3 SE at 10^5 samples."""
    from coopws.model.robot_files import parse_robot

    from .support import arm_toml, random_arm

    robot = parse_robot(arm_toml(random_arm(np.random.default_rng(1002)), "g"), "g.toml")
    box = robot.fk_bounds() * 1.02
    points = np.random.default_rng(4).uniform(box[:, 0], box[:, 1], (100_000, 3))
    value, se = estimate(
        api.solve_points(robot, points).counts.m, float(np.prod(box[:, 1] - box[:, 0]))
    )
    assert abs(value - robot.w1_exact()) < 3 * se, (value, se, robot.w1_exact())


PAPER = paper.table2()
PAPER_TABLE2_WF = {
    (d, a): PAPER.wf[i][k] for i, d in enumerate(PAPER.delta) for k, a in enumerate(PAPER.a)
}
# ours at N = 10^6 (precompute/science/table2.toml, precompute/README.md) for the rows that differ
OURS_TABLE2_WF_1E6 = {
    (2.936, 0.076): (1.971, 0.0056),
    (2.936, 0.406): (2.663, 0.0075),
    (2.936, 0.736): (3.427, 0.0093),
}


@pytest.mark.slow
def test_table2_all_nine_rows(tmp_path):
    """|Wf| (held count, ψ = 180°) against the paper's 10^4-sample values (their SE ≈ 0.06-0.12).

    δ = 0.276 and 1.606 agree with the paper and are asserted against it. δ = 2.936 does not: those
    rows are asserted against our own 10^6-sample values, and their difference to the paper is
    reported (a warning in the summary), not asserted: a fix that made them agree must not fail."""
    config = {
        **SMALL,
        "name": "table2",
        "samples": 100_000,
        "seed": 5,
        "chunk_size": 50_000,
        "delta": [0.276, 1.606, 2.936],
        "a": [0.076, 0.406, 0.736],
        "segments": ["2"],
        "lam": ["1/3"],
        "maps": {"resolution": 2},
    }
    tables = load_dataset(precompute(parse_study(config), tmp_path, quiet=True)).tables
    wf = tables["wf"]
    for (delta, a), published in PAPER_TABLE2_WF.items():
        row = wf[np.isclose(wf["delta"], delta) & np.isclose(wf["a"], a)].iloc[0]
        published_se = row["wf_se"] * np.sqrt(100_000 / PAPER.samples)
        if (delta, a) in OURS_TABLE2_WF_1E6:
            ours, ours_se = OURS_TABLE2_WF_1E6[delta, a]
            assert abs(row["wf"] - ours) < 3 * np.hypot(ours_se, row["wf_se"]), (
                delta,
                a,
                row["wf"],
                ours,
            )
            warnings.warn(
                f"Table 2 δ = {delta}, a = {a}: |Wf| = {row['wf']:.3f} ± {row['wf_se']:.3f}, "
                f"published {published} (difference {row['wf'] - published:+.3f} = "
                f"{(row['wf'] - published) / published_se:+.1f} of its SE)",
                stacklevel=1,
            )
            continue
        assert abs(row["wf"] - published) < 3 * np.hypot(published_se, row["wf_se"]), (
            delta,
            a,
            row["wf"],
            published,
        )
        assert abs(row["wf"] / published - 1) < 0.03


@pytest.mark.slow
def test_puma_optimum_for_lambda_one_third(tmp_path):
    """Held count: δ* near the paper's 0.9 m with a small a; pair count: a* = 1 at a small δ."""
    config = {
        "name": "puma-optimum",
        "robot1": "puma3",
        "box": [[-0.9, 0.9]] * 3,
        "samples": 4000,
        "seed": 2,
        "chunk_size": 4000,
        "delta": {"start": 0.0, "stop": 1.8, "num": 16},
        "a": [0.01, 0.5, 1.0],
        "segments": ["2"],
        "lam": ["1/3"],
        "maps": {"resolution": 2, "slices": []},
    }
    tables = load_dataset(precompute(parse_study(config), tmp_path, quiet=True)).tables
    opt = tables["optimum"].set_index("count")
    assert 0.6 <= opt.loc["held", "delta"] <= 1.1 and opt.loc["held", "a"] < 0.5
    assert opt.loc["pairs", "a"] == 1.0 and opt.loc["pairs", "delta"] <= 0.36


@pytest.mark.parametrize(
    "change",
    [
        {"seed": 4},
        {"samples": 1201},
        {"box": [[-2, 2], [-2, 2.5]]},
        {"delta": [0.276, 2.936]},
        {"a": [0.076, 0.406]},
        {"segments": ["2"]},
        {"lam": [0.0, 1.0]},
        {"yaw2_deg": 90.0},
        {"sampler": "sobol"},
        {"maps": {"resolution": 13, "cells": [{"delta": 1.87, "a": 1.0, "segment": "1"}]}},
        {"maps": {"resolution": 11, "cells": [{"delta": 1.87, "a": 0.5, "segment": "1"}]}},
    ],
)
def test_the_dataset_name_follows_every_field_that_determines_the_content(change):
    """Two studies that differ in one field that changes the tables (seed, N, box, grids, λ, ψ,
    sampler, maps) write two datasets: a rerun of the other never reuses the chunks."""
    base = parse_study(SMALL)
    other = parse_study({**SMALL, **change})
    assert other.dataset_name != base.dataset_name
    assert other.dataset_name.startswith("tiny-")
    assert parse_study(dict(SMALL)).dataset_name == base.dataset_name  # and it is repeatable


def test_the_dataset_name_follows_the_robot_model_not_its_file_name(tmp_path):
    """A robot file edited in place (another link length, the same name and path) names another
    dataset, as robot 1 (helped by the built-in planar2) and as robot 2; the same model written
    again keeps the name."""
    text = (ROOT / "coopws" / "data" / "robots" / "planar2.toml").read_text()
    assert text.count("a = 1.0") >= 1
    arm = tmp_path / "arm.toml"
    arm.write_text(text)
    study = {**SMALL, "robot1": "arm.toml", "robot2": "planar2"}
    first = parse_study(study, "s.toml", tmp_path).dataset_name
    arm.write_text(text)
    assert parse_study(study, "s.toml", tmp_path).dataset_name == first
    arm.write_text(text.replace("a = 1.0", "a = 0.95", 1))
    assert parse_study(study, "s.toml", tmp_path).dataset_name != first
    arm.write_text(text)
    helper = tmp_path / "helper.toml"
    helper.write_text(text.replace("a = 1.0", "a = 0.95", 1))
    with_helper = parse_study({**study, "robot2": "helper.toml"}, "s.toml", tmp_path)
    helper.write_text(text)
    same_helper = parse_study({**study, "robot2": "helper.toml"}, "s.toml", tmp_path)
    assert with_helper.dataset_name != same_helper.dataset_name


def test_the_samples_table_holds_each_chunk_at_its_own_points(resumable):
    """24 chunks of 50: row i of samples.parquet holds chunk i // 50's count of sample i (the chunks
    read by index, whatever order the directory lists them in), and that count is the closed-form
    planar IK's in-limit solutions at the row's (x, y)."""
    _, reference = resumable
    samples = pd.read_parquet(reference / "samples.parquet")
    chunks = [np.load(reference / "chunks" / f"samples_{k:05d}.npz") for k in range(24)]
    assert not (reference / "chunks" / "samples_00024.npz").exists()
    for column in ("m1", "out1", "failed1"):
        np.testing.assert_array_equal(
            samples[column].to_numpy(), np.concatenate([c[column] for c in chunks]), column
        )
    points = samples[["x", "y"]].to_numpy()
    q, margin = oracles.planar2(points)
    m = oracles.in_limits(q, [(-120.0, 120.0)] * 2).sum(axis=1)
    clear = margin > 1e-6
    assert clear.sum() > 1100
    np.testing.assert_array_equal(samples["m1"].to_numpy()[clear], m[clear])


def test_query_lists_exactly_the_tied_cells_and_the_grid(capsys, resumable):
    """`coopws query --json`: per (segment, λ) the optimum row of optimum.parquet, its ties the
    omega rows marked tied (no more, no fewer) and its grid every cell of that segment and λ."""
    from coopws.cli import main as cli

    _, reference = resumable
    omega = pd.read_parquet(reference / "omega.parquet")
    optimum = pd.read_parquet(reference / "optimum.parquet")
    capsys.readouterr()
    assert cli.main(["query", str(reference), "--json"]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    held = optimum[optimum["count"] == "held"]
    assert len(records) == len(held) == 2 * 3
    partial = 0
    for r in records:
        cells = omega[
            (omega["count"] == "held")
            & (omega["segment"] == r["segment"])
            & np.isclose(omega["lam"], r["lam"], atol=1e-12)
        ]
        (row,) = held[
            (held["segment"] == r["segment"]) & np.isclose(held["lam"], r["lam"], atol=1e-12)
        ].itertuples()
        assert (r["delta"], r["a"], r["omega"], r["omega_se"]) == (
            row.delta,
            row.a,
            row.omega,
            row.omega_se,
        )
        tied = cells[cells["tied"]]
        assert sorted((t["delta"], t["a"]) for t in r["tied"]) == sorted(
            zip(tied["delta"], tied["a"])
        )
        assert (row.delta, row.a) in {(t["delta"], t["a"]) for t in r["tied"]}
        assert len(r["grid"]) == len(cells) == 9
        partial += len(tied) < len(cells)
    assert partial > 0
