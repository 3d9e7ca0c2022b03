"""Every README `coopws robots`, `solve`, `measure` and `query` command runs (servers, clusters and
paper-scale runs excepted): exit status 0 and output of the promised shape. Queries run on small
datasets of the studies the README names; `measure` runs with fewer samples."""

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from coopws.study.config import parse_study
from coopws.study.pose_config import parse_pose_study
from coopws.study.pose_study import pose_study
from coopws.study.run import precompute

from .support import COOPWS, study_toml
from .support import SMALL as SMALL_STUDY
from .support import TINY_POSE_STUDY as TINY

ROOT = Path(__file__).resolve().parents[1]
VERBS = ("robots", "solve", "measure", "query")
# small stand-ins for the README's datasets: the same robots, segments and λ
SMALL = {
    "puma": {
        "name": "puma",
        "robot1": "puma3",
        "box": [[-0.9, 0.9]] * 3,
        "samples": 200,
        "seed": 1,
        "delta": [0.5, 0.9],
        "a": [0.5, 1.0],
        "segments": ["2", "3"],
        "lam": [0.0, "1/3", 1.0],
        "maps": {"resolution": 2, "slices": []},
    },
    "ur5": {
        "name": "ur5",
        "robot1": "ur5",
        "robot2": ["ur5", "ur10"],
        "samples": 200,
        "seed": 1,
        "delta": [0.5, 0.9],
        "a": [0.5, 1.0],
        "segments": ["3"],
        "lam": [0.0, "1/3", 1.0],
        "maps": {"resolution": 2, "slices": []},
    },
}


def readme_commands() -> list[str]:
    commands = []
    for line in (ROOT / "README.md").read_text(encoding="utf-8").splitlines():
        if line.startswith(".venv/bin/coopws "):
            command = line.split("  #")[0].strip()
            if shlex.split(command)[1] in VERBS:
                commands.append(command)
    return commands


# the README's pose study, as small: its helpers, rolls, segment 3, λ = 1/3 and its floor
POSE = {**TINY, "name": "ur5-pose-failure", "delta": [0.8], "a": [0.5], "segments": ["3"]}
POSE |= {"samples": 20, "lam": ["1/3"], "collisions": {"floor_z": 0.0}}


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    root = tmp_path_factory.mktemp("readme")
    studies = {
        name: precompute(parse_study(config), root, quiet=True) for name, config in SMALL.items()
    }
    return studies | {POSE["name"]: pose_study(parse_pose_study(POSE), root, quiet=True)}


def test_the_readme_has_the_commands():
    verbs = {shlex.split(c)[1] for c in readme_commands()}
    assert verbs == set(VERBS) and len(readme_commands()) >= 12


@pytest.mark.parametrize("command", readme_commands())
def test_readme_command_runs(command, datasets):
    args = shlex.split(command)[1:]
    args = [
        str(datasets[m.group(1)]) if (m := re.fullmatch(r"datasets/([\w-]+)-<digest>", a)) else a
        for a in args
    ]
    if args[0] == "measure":
        args[args.index("--samples") + 1] = "400"
    proc = subprocess.run(
        [COOPWS, *args],
        capture_output=True,
        text=True,
        cwd=ROOT,  # the README's paths (precompute/points.csv) are relative to the checkout
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines, command
    if "--json" in args:
        records = [json.loads(line) for line in lines]
        if args[0] == "solve" and "--points" in args:
            assert len(records) == 3
        if args[0] == "solve" and "--delta" in args:
            assert all({"m_f", "n_pairs"} <= set(r) for r in records)
        if args[0] == "query":
            assert all({"robot2", "delta", "a", "omega", "grid"} <= set(r) for r in records)
    if args[0] == "robots" and len(args) > 1:  # a robot file described
        assert any(line.startswith("segments (") for line in lines) and lines[-1].startswith("box")
    if args[0] == "solve" and "--points" in args and "--json" not in args:
        assert sum(line.startswith("robot=") for line in lines) == 3
    if args == ["robots"]:
        assert {"planar2", "puma3", "ur5"} <= {line.split("\t")[0] for line in lines}


# ---- the Quick start, verbatim -------------------------------------------------------------------
def quick_start() -> list[str]:
    """The commands of the README's Quick start block, comments cut."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## Quick start", 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    return [line.split("  #")[0].strip() for line in block.splitlines() if line.strip()]


def test_quick_start_is_install_solve_site_tests():
    commands = quick_start()
    assert commands[0] == "make install"
    assert commands[1].startswith(".venv/bin/coopws solve ")
    assert commands.index("make site SCALE=small") < commands.index("make site")
    assert commands[-1].startswith("make test")
    # "what to run" comes before "how it works"
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert text.index("## Quick start") < text.index("## How it works")


def _clean_copy(dest: Path) -> Path:
    """The files a clone has (tracked and new, not ignored): no .venv, datasets or public."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    ).stdout.split(b"\0")
    for name in filter(None, (n.decode() for n in listed)):
        source = ROOT / name
        if source.is_symlink():  # coopws/site_templates -> ../site_templates: a link, as git has it
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            (dest / name).symlink_to(source.readlink())
        elif source.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, dest / name)
    return dest


@pytest.mark.slow
def test_quick_start_runs_verbatim(tmp_path):
    """Each Quick start command on a clean copy, its output checked. `make install` is skipped: the
    venv running this test is that install (`make` is pointed at it and told not to remake it);
    `make site` at paper scale and `make test*` are skipped (minutes; the suite is this run)."""
    venv = Path(sys.prefix)
    stamp = venv / ".installed-stamp"
    if not stamp.is_file():
        pytest.skip("not running from a `make install` venv")
    repo = _clean_copy(tmp_path / "clone")
    # one small study stands in for precompute/small/*.toml, which take minutes, and one coarse map
    # of one pose arm for the reachability maps
    (repo / "tiny.toml").write_text(study_toml({**SMALL_STUDY, "name": "tiny"}))
    ran = []
    for command in quick_start():
        words = shlex.split(command)
        if command == "make install" or command == "make site" or words[1:2] == ["test-fast"]:
            continue
        if words[0] == ".venv/bin/coopws":
            proc = subprocess.run(
                [str(venv / "bin" / "coopws"), *words[1:]], cwd=repo, capture_output=True, text=True
            )
            assert proc.returncode == 0, proc.stderr
            head, *configs = proc.stdout.splitlines()
            assert re.match(r"robot=puma3  point=\[0\.4, 0\.2, 0\.3\]  paths=\d+ .* m=4 ", head)
            assert len(configs) >= 4 and all("joints_deg=" in c for c in configs)
        else:
            assert words[:2] == ["make", "site"], command
            make = [*words, f"VENV={venv}", "-o", str(stamp), "SITE_CONFIGS=tiny.toml"]
            make += ["REACH_ROBOTS=ur5-pose", "REACH_ARGS=--voxel 0.4 --orientations 2"]
            proc = subprocess.run(make, cwd=repo, capture_output=True, text=True)
            assert proc.returncode == 0, proc.stderr[-2000:]
            assert (repo / "public" / "index.html").is_file()
            assert (repo / "public" / "tiny-maps.html").is_file()
            assert (repo / "public" / "reach-ur5-pose.html").is_file()
            names = sorted(p.name for p in (repo / "datasets").iterdir())
            assert len(names) == 2 and names[0].startswith("tiny-"), names
            assert names[1].startswith("ur5-pose-reach-"), names
        ran.append(command)
    assert len(ran) == 2  # the first solve and the small site


def test_the_example_csvs_ship_with_a_header_row():
    for name, header in [
        ("points.csv", "x,y,z"),
        ("points-xy.csv", "x,y"),
        ("poses.csv", "x,y,z,qw,qx,qy,qz"),
    ]:
        text = (ROOT / "precompute" / name).read_text(encoding="utf-8")
        assert (
            text.splitlines()[0] == header
            and f"precompute/{name}" in (ROOT / "README.md").read_text()
        )


def test_the_readme_names_every_built_in_robot():
    """The comment on the README's `coopws robots` line lists what the command lists."""
    from coopws.model.robot_files import builtin_names

    [line] = [
        c for c in _readme_lines() if c.split("#")[0].split() == [".venv/bin/coopws", "robots"]
    ]
    named = set(re.findall(r"[\w-]+", line.split("#", 1)[1].split(":", 1)[1]))
    assert named == set(builtin_names())


def _readme_lines() -> list[str]:
    return (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
