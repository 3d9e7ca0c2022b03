"""What several test modules share: the command line, random arms and their oracle forms, the tiny
study, and headless Chromium. Test modules import from here, never from each other."""

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopws import api
from coopws.cli import main as cli
from coopws.model.poses import poses_from
from coopws.model.robot_files import load_robot
from coopws.study.dataset import load_dataset
from coopws.study.schema import TABLES

from . import oracle_pieper_batch as pieper_batch

# ---- the command line ----------------------------------------------------------------------------


COOPWS = str(Path(sys.executable).with_name("coopws"))


def run(*args, check=True):
    """Run the ``coopws`` command with ``args``; assert it succeeded unless ``check`` is false."""
    proc = subprocess.run([COOPWS, *map(str, args)], capture_output=True, text=True)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


# ---- random arms (modified-DH rows for tests/oracle_pieper.py) and their counts ---------------
def random_twist(rng):
    while True:
        t = rng.uniform(-170, 170)
        if abs((t + 45) % 90 - 45) > 5:
            return float(t)


def random_limits(rng):
    kind = rng.integers(3)
    if kind == 0:  # wider than 360°: some angles have two configurations
        lo = rng.uniform(-230, -150)
        return float(lo), float(lo + rng.uniform(370, 430))
    lo = rng.uniform(-180, -20)
    return float(lo), float(rng.uniform(20, 180))


def random_arm(rng, degenerate=None, joints=3):
    rows = []
    for k in range(joints):
        lo, hi = random_limits(rng)
        rows.append(
            (
                random_twist(rng),
                float(rng.uniform(0.05, 0.6)) if k else float(rng.uniform(0, 0.3)),
                float(rng.uniform(-0.3, 0.3)),
                float(rng.uniform(-180, 180)),
                lo,
                hi,
            )
        )
    if degenerate == "a1=0":
        rows[1] = (rows[1][0], 0.0) + rows[1][2:]
    if degenerate == "alpha1=0":
        rows[1] = (0.0,) + rows[1][1:]
    tool = (
        random_twist(rng),
        float(rng.uniform(-0.3, 0.3)),
        float(rng.uniform(0.1, 0.5)),
        float(rng.uniform(-180, 180)),
    )
    return {"rows": rows, "tool": tool}


def arm_toml(arm, name):
    lines = [f'name = "{name}"', 'convention = "modified"', 'source = "random test arm"']
    if len(arm["rows"]) == 6:
        lines.append('task = "pose"')
    for alpha, a, d, offset, lo, hi in arm["rows"]:
        lines += [
            "[[joints]]",
            f"alpha_deg = {alpha!r}",
            f"a = {a!r}",
            f"d = {d!r}",
            f"offset_deg = {offset!r}",
            f"min_deg = {lo!r}",
            f"max_deg = {hi!r}",
        ]
    alpha, a, d, theta = arm["tool"]
    lines += [
        "[tool]",
        f"alpha_deg = {alpha!r}",
        f"a = {a!r}",
        f"d = {d!r}",
        f"theta_deg = {theta!r}",
    ]
    return "\n".join(lines) + "\n"


def planar_toml(arm, name):
    lines = [f'name = "{name}"', 'convention = "standard"', "planar = true"]
    for l, offset, lo, hi in arm["links"]:
        lines += [
            "[[joints]]",
            "alpha_deg = 0.0",
            f"a = {l!r}",
            "d = 0.0",
            f"offset_deg = {offset!r}",
            f"min_deg = {lo!r}",
            f"max_deg = {hi!r}",
        ]
    return "\n".join(lines) + "\n"


def draw_points(rng, arm, fk, limits_deg, n, dim):
    """Half FK of in-limit configurations, half uniform in the reach box."""
    lim = np.radians(np.asarray(limits_deg))
    q = rng.uniform(lim[:, 0], lim[:, 1], (n // 2, len(limits_deg)))
    inside = np.array([fk(arm, qi) for qi in q])
    reach = np.abs(inside).max() * 1.1
    return np.vstack([inside, rng.uniform(-reach, reach, (n - n // 2, dim))])


def compare(robot, arm, points, oracle_counts, fk):
    """coopws's counts at ``points`` against ``oracle_counts(arm, points)`` → (m, explained): how
    many differ and how many of those a flag explains; every reported configuration's FK residual
    is checked."""
    sol = api.solve_points(robot, points)
    counts = sol.counts
    assert counts.failed.sum() == 0, "failed paths after retries"
    m, flagged = oracle_counts(arm, points)
    for t, p in enumerate(points):
        inside = counts.weight[t] > 0
        for q in counts.q[t][inside]:
            assert np.abs(fk(arm, q) - p).max() <= 1e-9, "FK residual of a reported configuration"
    differ = counts.m != m
    return int(differ.sum()), int((differ & flagged).sum()), counts


def per_target(ik):
    """A closed form solved one target at a time, as ``compare``'s (m, explained) over all."""

    def counts(arm, points):
        out = [ik(arm, p) for p in points]
        return np.array([m for _, m, _ in out]), np.array([any(f.values()) for _, _, f in out])

    return counts


def pieper_counts(arm, points):
    """Pieper's closed form over every point at once (``oracle_pieper_batch``)."""
    return pieper_batch.ik3(arm, points)[2:]


# The same arms as modified-DH rows for the oracle, converted by hand from the files' standard DH
# (Rz(θ_k) Tz(d_k) · Tx(a_k) Rx(α_k): row k's a, α move to the next row; the tool's d stays).
ORACLE_ARMS = {
    "ur5": {
        "rows": [
            (0.0, 0.0, 0.089159, 0.0, -360.0, 360.0),
            (90.0, 0.0, 0.0, 0.0, -360.0, 360.0),
            (0.0, -0.425, 0.0, 0.0, -360.0, 360.0),
        ],
        "tool": (0.0, -0.39225, 0.10915, 0.0),
    },
    "ur10": {
        "rows": [
            (0.0, 0.0, 0.1273, 0.0, -360.0, 360.0),
            (90.0, 0.0, 0.0, 0.0, -360.0, 360.0),
            (0.0, -0.612, 0.0, 0.0, -360.0, 360.0),
        ],
        "tool": (0.0, -0.5723, 0.163941, 0.0),
    },
    "irb120": {
        "rows": [
            (0.0, 0.0, 0.290, 0.0, -165.0, 165.0),
            (-90.0, 0.0, 0.0, -90.0, -110.0, 110.0),
            (0.0, 0.270, 0.0, 0.0, -110.0, 70.0),
        ],
        "tool": (-90.0, 0.070, 0.302, 0.0),
    },
}

PUMA_ARM = {
    "rows": [
        (0.0, 0.0, 0.0, 0.0, -160.0, 160.0),
        (-90.0, 0.0, 0.2435, 0.0, -225.0, 45.0),
        (0.0, 0.4318, -0.0934, 0.0, -45.0, 225.0),
    ],
    "tool": (90.0, -0.0203, 0.4331, 0.0),
}


# ---- the tiny study --------------------------------------------------------------------------
SMALL = {
    "name": "tiny",
    "robot1": "planar2",
    "box": [[-2, 2], [-2, 2]],
    "samples": 1200,
    "seed": 3,
    "chunk_size": 300,
    "delta": {"start": 0.276, "stop": 2.936, "num": 3},
    "a": [0.076, 0.406, 0.736],
    "segments": ["1", "2"],
    "lam": [0.0, "1/3", 1.0],
    "maps": {"resolution": 11, "cells": [{"delta": 1.87, "a": 1.0, "segment": "1"}]},
}

# the tiny pose fault-tolerance study (tests/test_pose_study.py, and with [collisions]
# tests/test_pose_study_collisions.py)
TINY_POSE_STUDY = {
    "kind": "pose-failure",
    "name": "tiny-pose",
    "robot1": "ur5-pose",
    "robot2": ["ur5-pose", "ur10-pose"],
    "samples": 40,
    "seed": 3,
    "chunk_size": 10,
    "delta": [0.5, 1.0],
    "a": [0.5],
    "segments": ["1", "3"],  # segment 1 runs along joint 1's axis: it holds nothing
    "roll_deg": [0.0, 90.0],
    "lam": [0.0, "1/3", 1.0],
}


def assert_precompute_refuses(tmp_path, text: str, field: str) -> None:
    """``coopws precompute`` of a study TOML ``text``: exit 2, one line naming ``field``, and
    nothing written."""
    config = tmp_path / "bad.toml"
    config.write_text(text)
    proc = run("precompute", config, "--out", tmp_path / "out", check=False)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert field in proc.stderr and not (tmp_path / "out").exists()


def study_toml(config: dict) -> str:
    def value(v):
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        # TOML writes non-finite floats as nan and inf
        return str(v) if isinstance(v, float) and not math.isfinite(v) else json.dumps(v)

    lines = [f"{k} = {value(v)}" for k, v in config.items() if k != "maps"]
    if "maps" in config:
        lines.append("[maps]")
        lines += [f"{k} = {value(v)}" for k, v in config["maps"].items() if k != "cells"]
        for cell in config["maps"].get("cells", []):
            lines.append("[[maps.cells]]")
            lines += [f"{k} = {value(v)}" for k, v in cell.items()]
    return "\n".join(lines) + "\n"


def assert_same_dataset(a: Path, b: Path):
    (meta_a, tables_a), (meta_b, tables_b) = (
        (ds.meta, ds.tables) for ds in map(load_dataset, (a, b))
    )
    for name in TABLES:
        pd.testing.assert_frame_equal(tables_a[name], tables_b[name], check_exact=True)
    for key in ("timings", "host", "run"):  # how and where it ran, not what it computed
        meta_a.pop(key), meta_b.pop(key)
    for system in meta_a["systems"] + meta_b["systems"]:
        system["start_stats"].pop("seconds", None)
    assert meta_a == meta_b


# ---- headless Chromium ------------------------------------------------------------------------
# the live viewer's pages: software WebGL redraws every frame, at a cost that grows with the pixels
VIEWER_VIEWPORT = {"width": 400, "height": 300}
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def chromium_or_skip() -> str:
    """Debian's chromium; skips locally when it is missing, fails where CI requires the browser."""
    path = "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else shutil.which("chromium")
    if path is None:
        if os.environ.get("COOPWS_REQUIRE_BROWSER"):
            pytest.fail(
                "chromium is required here (COOPWS_REQUIRE_BROWSER) but not installed: "
                "make chromium"
            )
        pytest.skip("chromium is not installed (make chromium)")
    return path


def solve_json(capsys, *args) -> dict:
    capsys.readouterr()  # drop what came before (viser's banner)
    assert cli.main(["solve", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out.splitlines()[0])


def ur_pose(q) -> list[float]:
    """The pose row of ur5-pose's tool frame at joint angles q (radians)."""
    frame = load_robot("ur5-pose").fk_pose(np.array(q))
    return poses_from(frame[:3, 3], frame[:3, :3])[0].tolist()


def pose(handle) -> np.ndarray:
    w, x, y, z = handle.wxyz
    out = np.eye(4)
    out[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    out[:3, 3] = handle.position
    return out


KILL_BEFORE_RENAME = """
import os, signal
_replace, _seen = os.replace, [0]
def _replace_or_die(src, dst, *args, **kwargs):
    if "/chunks/" in str(dst):
        _seen[0] += 1
        if _seen[0] == {n}:
            os.kill(os.getpid(), signal.SIGKILL)
    return _replace(src, dst, *args, **kwargs)
os.replace = _replace_or_die
"""


def run_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "coopws", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


def haar_angle_cdf(theta):
    """P(angle ≤ θ) under the Haar measure: the density (1 − cos θ)/π on [0, π]."""
    return (theta - np.sin(theta)) / math.pi


def rotation_angles(quat_wxyz: np.ndarray) -> np.ndarray:
    """The rotation angle in [0, π] of unit quaternions (scalar first)."""
    return 2.0 * np.arccos(np.clip(np.abs(quat_wxyz[:, 0]), 0.0, 1.0))


def reach_map_poses(config):
    """Every pose a reachability map of ``config`` solves (N, 7), block by block, and each
    position's offset from its voxel's lower corner (voxels, K, 3)."""
    from coopws.study.reach import blocks, sample_poses, voxel_grid

    grid = voxel_grid(config)
    every = blocks(grid)
    voxels = np.concatenate(every)
    poses = np.vstack([sample_poses(config, grid, b, v) for b, v in enumerate(every)])
    corners = grid.centres[voxels] - config.voxel / 2
    return poses, poses[:, :3].reshape(voxels.size, config.orientations, 3) - corners[:, None]


def same_endpoint_sets(a, b) -> bool:
    """Every target's successful endpoints are the same points in both results, in any order (to
    1e-8 relative to each point's size: a far, ill-conditioned endpoint moves with its rounding)."""
    for t in range(a.x.shape[0]):
        x, y = a.x[t][a.codes[t] == 0], b.x[t][b.codes[t] == 0]
        if x.shape != y.shape:
            return False
        gap = np.abs(x[:, None] - y[None]).max(axis=2).min(axis=1)
        if not (gap <= 1e-8 * (1 + np.abs(x).max(axis=1))).all():
            return False
    return True


def without_systems(directory: Path, tmp_path: Path) -> Path:
    """A copy of a written map or pose study whose metadata has no "systems", as an older coopws
    wrote it."""
    old = tmp_path / directory.name
    shutil.copytree(directory, old)
    meta = json.loads((old / "metadata.json").read_text())
    del meta["systems"]
    (old / "metadata.json").write_text(json.dumps(meta))
    return old
