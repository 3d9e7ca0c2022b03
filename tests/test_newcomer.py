"""What a first-time user meets on the command line (issue 24): `robots FILE`, help text on every
option, stdout holding the result alone, a finished dataset saying so, the progress bar counting
the work, measures named with units, file arms named by their `name`, query ties in words."""

import argparse
import json
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from coopws.cli.main import build_parser
from coopws.cli.query import _query_text
from coopws.study.config import parse_study
from coopws.study.dataset import load_dataset
from coopws.study.run import precompute, work

from .support import COOPWS, SMALL, run, study_toml

ROOT = Path(__file__).resolve().parents[1]
ARMS = ROOT / "precompute" / "arms"


def test_every_option_of_every_verb_has_help_text():
    parser = build_parser()
    (verbs,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    missing = []
    for name, sub in verbs.choices.items():
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if not action.help or action.help == argparse.SUPPRESS:
                missing.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
    assert missing == []
    assert len(verbs.choices) >= 7


def test_robots_file_describes_joints_segments_reach_and_box():
    text = run("robots", ARMS / "puma-urdf.toml").stdout
    assert text.startswith("puma560-urdf: position arm, 3 joints, URDF puma560.urdf, spatial")
    assert "1 waist: axis [0, 0, 1], origin [0, 0, 0] m, limits [-160, 160]°" in text
    assert "3 elbow: axis [0, 1, 0], origin [0.4318, 0.2435, 0] m, limits [-45, 225]°" in text
    assert "  2: joint 2 (shoulder), length 0.495725 m" in text
    assert "  tool: joint 3 (elbow), length 0.4331 m" in text
    assert "reach: ≤ " in text and "box (the default sampling box S): [-0.94, 0.94]" in text
    d = json.loads(run("robots", ARMS / "puma-urdf.toml", "--json").stdout)
    assert [j["name"] for j in d["joints"]] == ["waist", "shoulder", "elbow"]
    assert [(g["label"], g["body"], g["joint"]) for g in d["segments"]] == [
        ("2", 2, "shoulder"),
        ("3", 3, "elbow"),
        ("tool", 3, "elbow"),
    ]
    assert d["joints"][2]["limits_deg"] == [-45.0, 225.0] and d["reach_m"] > 0.9
    assert len(d["box_m"]) == 3 and d["held"] == []
    listing = run("robots", "--json").stdout.splitlines()
    assert {"planar2", "puma3"} <= {json.loads(line)["name"] for line in listing}


def test_robots_refuses_a_missing_file_in_one_line():
    proc = run("robots", "nosuch.toml", check=False)
    assert proc.returncode == 2 and proc.stdout == "" and proc.stderr.count("\n") == 1


def test_precompute_prints_the_dataset_path_alone_and_a_finished_dataset_says_so(tmp_path):
    # Sobol rounds 40 samples up to 2 x 32: a note, which goes to stderr
    config = {
        **SMALL,
        "samples": 40,
        "sampler": "sobol",
        "replicates": 2,
        "maps": {"resolution": 3},
    }
    (tmp_path / "s.toml").write_text(study_toml(config))
    shell = f'd=$("{COOPWS}" precompute s.toml --out out --quiet) && printf "%s" "$d"'
    proc = subprocess.run(["bash", "-c", shell], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "\n" not in proc.stdout and (tmp_path / proc.stdout / "metadata.json").is_file()
    assert "note: Sobol: 40 samples rounded up" in proc.stderr
    again = subprocess.run(
        [COOPWS, "precompute", "s.toml", "--out", "out", "--quiet"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert again.stdout.splitlines() == [proc.stdout]
    n = len(list((tmp_path / proc.stdout / "chunks").glob("*.npz")))
    assert f"dataset complete: reused {n} of {n} chunks" in again.stderr and n > 1


def test_the_progress_bar_counts_cells_times_points(tmp_path, capsys):
    maps = {**SMALL["maps"], "resolution": 3}  # one map cell
    study = parse_study({**SMALL, "samples": 40, "chunk_size": 20, "maps": maps})
    # 1 for robot 1, and per helper and (ψ, δ): one W∩ cell and segments × a Wf cells
    assert work(study, "samples", 10) == 10 * (1 + 3 * (1 + 2 * 3))
    assert work(study, "maps", 10) == 10 * (1 + 1)
    precompute(study, tmp_path, quiet=False)
    err = capsys.readouterr().err
    total = 40 * 22 + 9 * 2
    assert f"{total}/{total}" in err.replace("\r", "\n") and "cell·pt" in err
    assert "paths_per_s" in err


def test_measure_names_its_measures_with_units():
    args = ["measure", "planar2", "--samples", "100", "--seed", "1", "--delta", "1.606"]
    record = json.loads(run(*args, "--a", "0.406", "--segment", "2", "--json").stdout)
    assert record["names"]["wcap"] == "|W∩|" and record["names"]["W1"] == "|W1|"
    assert record["names"]["wf"] == "|Wf| (m_f)"
    assert record["units"]["W1"] == record["units"]["wf"] == "m^2" and "wcap" in record
    text = run(*args).stdout
    assert text.startswith("|W1| (W1) = ") and " m^2" in text.splitlines()[0]


AXES = ("yaw2", "delta", "a")  # a position study's cells


def test_query_text_shows_helper_ties_in_words():
    row = pd.Series(
        {"robot2": "ur10", "helper_rank": 2, "helper_tied": True, "segment": "3", "lam": 1 / 3,
         "count": "held", "delta": 0.8, "a": 0.5, "yaw2": 180.0, "omega": 0.1, "omega_se": 0.01}
    )  # fmt: skip
    cells = pd.DataFrame(
        [{"yaw2": 180.0, "delta": 0.8, "a": 0.5, "omega": 0.1, "omega_se": 0.01, "tied": True}]
    )
    text = _query_text("ds", row, cells, cells, 2, AXES)
    assert "(helper rank 2 of 2, tied with the best; helper_tied = True)" in text
    assert ": 1 cell: (δ 0.8, a 0.5)" in text and "cell(s)" not in text
    two = pd.concat([cells, cells.assign(a=1.0)])
    assert ": 2 cells: " in _query_text("ds", row, two, two, 2, AXES)


@pytest.mark.slow
def test_an_arm_from_a_file_is_named_by_its_name_in_dataset_and_site(tmp_path):
    from coopws.report.site import build_site

    shutil.copy(ARMS / "puma-urdf.toml", tmp_path / "puma-urdf.toml")
    shutil.copy(ARMS / "puma560.urdf", tmp_path / "puma560.urdf")
    config = {
        "name": "named",
        "robot1": "puma-urdf.toml",
        "samples": 20,
        "seed": 1,
        "delta": [0.9],
        "a": [0.5],
        "segments": ["3"],
        "lam": [0.0],
        "maps": {"resolution": 2, "slices": []},
    }
    study = parse_study(config, "named.toml", tmp_path)
    assert study.robot1 == "puma560-urdf" and study.robot2 == ("puma560-urdf",)
    ds = load_dataset(precompute(study, tmp_path / "datasets", quiet=True))
    assert set(ds.tables["wf"]["robot2"]) == {"puma560-urdf"}
    assert set(ds.models()) == {"puma560-urdf"}
    out = build_site([ds.path], tmp_path / "public")
    pages = "".join(p.read_text(encoding="utf-8") for p in out.glob("*.html"))
    assert "Robot puma560-urdf" in pages and "puma-urdf.toml" not in pages
