"""Bad input on the command line: one line naming the field and the value, exit status 2, nothing
written (the working directory is unchanged) and no traceback."""

import errno
import os
import subprocess
import sys

import pytest

from coopws.cli.main import main
from coopws.study.config import parse_study
from coopws.study.run import precompute

JOINT = "[[joints]]\nalpha_deg = 0\na = 1\nd = 0\nmin_deg = -90\nmax_deg = 90\n"
PLANAR = 'convention = "standard"\nplanar = true\n'
ARM = PLANAR + JOINT + JOINT
TOOL = "[tool]\nalpha_deg = 0\na = 1\nd = 0\n"
STUDY = 'name = "bad"\nrobot1 = "planar2"\nsamples = 100\ndelta = [1.0]\na = [0.5]\nlam = [0.5]\n'
FAILURE = ["--delta", "1", "--a", "0.5", "--segment", "2"]

# (id, files to write, arguments, text the one line must contain: the field and the value)
CASES = [
    # points CSV
    (
        "csv-missing-column",
        {"p.csv": "x,z\n1,1\n"},
        ["solve", "planar2", "--points", "p.csv"],
        ["column", "'y'"],
    ),
    (
        "csv-text-cell",
        {"p.csv": "x,y\n1,1\n1,abc\n"},
        ["solve", "planar2", "--points", "p.csv"],
        ["row 2, column y", "'abc'"],
    ),
    (
        "csv-nan-cell",
        {"p.csv": "x,y\n1,nan\n"},
        ["solve", "planar2", "--points", "p.csv"],
        ["row 1, column y", "nan"],
    ),
    (
        "csv-empty-cell",
        {"p.csv": "x,y\n,1\n"},
        ["solve", "planar2", "--points", "p.csv"],
        ["row 1, column x", "nan"],
    ),
    (
        "csv-inf-cell",
        {"p.csv": "x,y,z\n1,2,inf\n"},
        ["solve", "puma3", "--points", "p.csv"],
        ["row 1, column z", "inf"],
    ),
    (
        "csv-3d-for-planar",
        {"p.csv": "x,y,z\n1,1,1\n"},
        ["solve", "planar2", "--points", "p.csv"],
        ["column", "'z'", "2D"],
    ),
    (
        "csv-2d-for-spatial",
        {"p.csv": "x,y\n1,1\n"},
        ["solve", "puma3", "--points", "p.csv"],
        ["column", "'z'"],
    ),
    (
        "csv-unparseable",
        {"p.csv": 'x,y\n"1,2\n'},
        ["solve", "planar2", "--points", "p.csv"],
        ["--points", "'p.csv'", "CSV"],
    ),
    (
        "csv-binary",
        {"p.csv": b"\xff\xfe\x00x,y\n1"},
        ["solve", "planar2", "--points", "p.csv"],
        ["--points", "'p.csv'", "CSV"],
    ),
    (
        "csv-no-rows",
        {"p.csv": "x,y\n"},
        ["solve", "planar2", "--points", "p.csv"],
        ["--points", "has no rows"],
    ),
    (
        "csv-and-point",
        {"p.csv": "x,y\n1,1\n"},
        ["solve", "planar2", "1", "1", "--points", "p.csv"],
        ["coords", "[1.0, 1.0]"],
    ),
    (
        "csv-and-quat",
        {"p.csv": "x,y,z,qw,qx,qy,qz\n0.3,0.2,0.4,1,0,0,0\n"},
        ["solve", "ur5-pose", "--points", "p.csv", "--quat", "1", "0", "0", "0"],
        ["--quat", "[1.0, 0.0, 0.0, 0.0]", "not both"],
    ),
    (
        "csv-pose-not-unit",
        {"p.csv": "x,y,z,qw,qx,qy,qz\n0.3,0.2,0.4,1,0,0,0\n0.3,0.2,0.4,0.5,0.5,0.5,0.4\n"},
        ["solve", "ur5-pose", "--points", "p.csv"],
        ["quaternion (row 2)", "[0.5, 0.5, 0.5, 0.4]", "unit norm"],
    ),
    # robot files
    (
        "robot-1-joint",
        {"arm.toml": PLANAR + JOINT},
        ["solve", "arm.toml", "1", "0"],
        ["arm.toml: joints", "2 joints", "got 1"],
    ),
    (
        "robot-4-joints",
        {"arm.toml": 'convention = "standard"\n' + JOINT * 4},
        ["solve", "arm.toml", "1", "0"],
        ["arm.toml: joints", "3 joints", "got 4"],
    ),
    (
        "robot-tool-not-number",
        {"arm.toml": ARM + TOOL.replace("a = 1", 'a = "x"')},
        ["solve", "arm.toml", "1", "0"],
        ["tool, field a", "'x'"],
    ),
    (
        "robot-tool-missing-field",
        {"arm.toml": ARM + TOOL.replace("a = 1\n", "")},
        ["solve", "arm.toml", "1", "0"],
        ["tool, field a", "is missing"],
    ),
    (
        "robot-tool-unknown-key",
        {"arm.toml": ARM + TOOL + "colour = 1\n"},
        ["solve", "arm.toml", "1", "0"],
        ["tool, field colour", "unknown key"],
    ),
    (
        "robot-tool-planar-alpha",
        {"arm.toml": ARM + TOOL.replace("alpha_deg = 0", "alpha_deg = 30")},
        ["solve", "arm.toml", "1", "0"],
        ["tool, field alpha_deg", "30.0"],
    ),
    (
        "robot-tool-not-table",
        {"arm.toml": "tool = 5\n" + ARM},
        ["solve", "arm.toml", "1", "0"],
        ["tool", "5"],
    ),
    (
        "robot-not-utf8",
        {"arm.toml": ('name = "caf\u00e9"\n' + ARM).encode("latin-1")},
        ["solve", "arm.toml", "1", "0"],
        ["robot", "'arm.toml'", "UnicodeDecodeError"],
    ),
    (
        "robot-planar-not-bool",
        {"arm.toml": ARM.replace("planar = true", 'planar = "yes"')},
        ["solve", "arm.toml", "1", "0"],
        ["planar", "'yes'"],
    ),
    (
        "robot-empty-name",
        {"arm.toml": 'name = ""\n' + ARM},
        ["solve", "arm.toml", "1", "0"],
        ["name", "''"],
    ),
    (
        "robot-inf",
        {"arm.toml": ARM.replace("a = 1", "a = inf", 1)},
        ["solve", "arm.toml", "1", "0"],
        ["joint 1, field a", "inf"],
    ),
    (
        "robot-nan",
        {"arm.toml": ARM.replace("max_deg = 90", "max_deg = nan", 1)},
        ["solve", "arm.toml", "1", "0"],
        ["joint 1, field max_deg", "nan"],
    ),
    # arguments
    (
        "robot2-unknown",
        {},
        ["solve", "planar2", "1", "0.5", *FAILURE, "--robot2", "nosuch"],
        ["--robot2", "'nosuch'"],
    ),
    (
        "robot2-other-dimension",
        {},
        ["solve", "planar2", "1", "0.5", *FAILURE, "--robot2", "puma3"],
        ["robot2", "'puma3'", "3D"],
    ),
    ("seed-negative", {}, ["solve", "planar2", "1", "0.5", "--seed", "-1"], ["--seed", "'-1'"]),
    (
        "delta-inf",
        {},
        ["solve", "planar2", "1", "0.5", "--delta", "inf", "--a", "0.5", "--segment", "2"],
        ["--delta", "'inf'"],
    ),
    (
        "yaw2-nan",
        {},
        ["solve", "planar2", "1", "0.5", *FAILURE, "--yaw2", "nan"],
        ["--yaw2", "'nan'"],
    ),
    (
        "yaw2-overflow",
        {},
        ["solve", "planar2", "1", "0.5", *FAILURE, "--yaw2", "1e400"],
        ["--yaw2", "'1e400'"],
    ),
    (
        "measure-box-count",
        {},
        ["measure", "planar2", "--samples", "100", "--seed", "1", "--box", "1,2,3"],
        ["--box", "'1,2,3'"],
    ),
    (
        "measure-box-text",
        {},
        ["measure", "planar2", "--samples", "100", "--seed", "1", "--box", "a,b,c,d"],
        ["--box", "'a,b,c,d'"],
    ),
    (
        "measure-box-lo-hi",
        {},
        ["measure", "planar2", "--samples", "100", "--seed", "1", "--box", "1,-1,-2,2"],
        ["--box", "lo must be below hi", "[1.0, -1.0]"],
    ),
    (
        "measure-box-nan",
        {},
        ["measure", "planar2", "--samples", "100", "--seed", "1", "--box", "nan,1,-2,2"],
        ["--box", "nan"],
    ),
    (
        "measure-box-too-small",
        {},
        ["measure", "planar2", "--samples", "100", "--seed", "1", "--box", "-1,1,-1,1"],
        ["--box", "does not hold the workspace"],
    ),
    (
        "measure-samples-1",
        {},
        ["measure", "planar2", "--samples", "1", "--seed", "1"],
        ["--samples", "(got 1)"],
    ),
    (
        "measure-samples-negative",
        {},
        ["measure", "planar2", "--samples", "-5", "--seed", "1"],
        ["--samples", "(got -5)"],
    ),
    (
        "measure-samples-text",
        {},
        ["measure", "planar2", "--samples", "x", "--seed", "1"],
        ["--samples", "'x'"],
    ),
    (
        "measure-replicates-mc",
        {},
        ["measure", "planar2", "--samples", "100", "--seed", "1", "--replicates", "3"],
        ["--replicates", "(got 3)"],
    ),
    (
        "precompute-workers-0",
        {"s.toml": STUDY},
        ["precompute", "s.toml", "--workers", "0", "--out", "out"],
        ["--workers", "(got 0)"],
    ),
    (
        "precompute-no-study-file",
        {},
        ["precompute", "nosuch.toml", "--out", "out"],
        ["study", "'nosuch.toml'", "no such file"],
    ),
    # study configs
    (
        "study-missing-samples",
        {"s.toml": STUDY.replace("samples = 100\n", "")},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: samples", "is missing"],
    ),
    (
        "study-missing-name",
        {"s.toml": STUDY.replace('name = "bad"\n', "")},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: name", "is missing"],
    ),
    (
        "study-name-leading-dash",
        {"s.toml": STUDY.replace('"bad"', '"-bad"')},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: name", "'-bad'"],
    ),
    (
        "study-name-leading-dot",
        {"s.toml": STUDY.replace('"bad"', '".bad"')},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: name", "'.bad'"],
    ),
    (
        "study-name-slash",
        {"s.toml": STUDY.replace('"bad"', '"a/b"')},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: name", "'a/b'"],
    ),
    (
        "study-name-space",
        {"s.toml": STUDY.replace('"bad"', '"a b"')},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: name", "'a b'"],
    ),
    (
        "study-name-non-ascii",
        {"s.toml": STUDY.replace('"bad"', '"caf\u00e9"')},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: name", "'caf\u00e9'"],
    ),
    (
        "study-name-empty",
        {"s.toml": STUDY.replace('"bad"', '""')},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: name", "''"],
    ),
    (
        "study-name-number",
        {"s.toml": STUDY.replace('"bad"', "5")},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: name", "5"],
    ),
    (
        "study-a-grid-above-1",
        {"s.toml": STUDY.replace("a = [0.5]", "a = [0.5, 1.2]")},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: a", "1.2"],
    ),
    (
        "study-a-range-below-0",
        {"s.toml": STUDY.replace("a = [0.5]", "a = {start = -0.1, stop = 1, num = 3}")},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: a", "-0.1"],
    ),
    (
        "study-maps-cell-a",
        {"s.toml": STUDY + '[[maps.cells]]\ndelta = 1\na = -0.5\nsegment = "2"\n'},
        ["precompute", "s.toml", "--out", "out"],
        ["maps.cells[1].a", "-0.5"],
    ),
    (
        "study-box-lo-above-hi",
        {"s.toml": STUDY + "box = [[2, -2], [-2, 2]]\n"},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: box", "[2.0, -2.0]"],
    ),
    (
        "study-box-lo-equals-hi",
        {"s.toml": STUDY + "box = [[-2, 2], [2, 2]]\n"},
        ["precompute", "s.toml", "--out", "out"],
        ["s.toml: box", "axis y", "[2.0, 2.0]"],
    ),
    (
        "study-slices-on-planar",
        {"s.toml": STUDY + '[maps]\nslices = ["x=0"]\n'},
        ["precompute", "s.toml", "--out", "out"],
        ["maps.slices", "'x=0'", "planar"],
    ),
    (
        "study-chunk-size-0",
        {"s.toml": STUDY + "chunk_size = 0\n"},
        ["precompute", "s.toml", "--out", "out"],
        ["chunk_size", "(got 0)"],
    ),
    # datasets
    (
        "query-not-a-dataset",
        {"notes.txt": "x"},
        ["query", "."],
        ["dataset", "'.'", "not a coopws dataset"],
    ),
    (
        "query-unfinished",
        {"run/chunks/samples_00000.npz": b""},
        ["query", "run"],
        ["dataset", "'run'", "unfinished"],
    ),
]


@pytest.mark.parametrize("files, args, needles", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_nothing_written(
    tmp_path, monkeypatch, capsys, files, args, needles
):
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(text if isinstance(text, bytes) else text.encode())
    monkeypatch.chdir(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2 and out == "", (code, out, err)
    assert err.startswith("coopws: error: ") and err.count("\n") == 1, err
    assert all(n in err for n in needles), (needles, err)
    assert sorted(tmp_path.rglob("*")) == before  # nothing written, not even an output directory


@pytest.fixture(scope="module")
def two_datasets_of_one_study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("same-study")
    config = {
        "name": "twice",
        "robot1": "planar2",
        "samples": 20,
        "delta": [1.0],
        "a": [0.5],
        "lam": [0.5],
        "chunk_size": 20,
        "maps": {"resolution": 2},
    }
    return [
        precompute(parse_study({**config, "seed": seed}), tmp / "datasets", quiet=True)
        for seed in (1, 2)
    ]


def test_query_unknown_segment(two_datasets_of_one_study, capsys):
    assert main(["query", str(two_datasets_of_one_study[0]), "--segment", "7"]) == 2
    out, err = capsys.readouterr()
    assert (
        out == ""
        and err.count("\n") == 1
        and "--segment" in err
        and "'7'" in err
        and "has 1, 2" in err
    )


def test_site_refuses_two_datasets_of_one_study(two_datasets_of_one_study, tmp_path, capsys):
    first, second = two_datasets_of_one_study
    assert (
        main(["site", "--datasets", str(first), str(second), "--out", str(tmp_path / "site")]) == 2
    )
    out, err = capsys.readouterr()
    assert (
        out == ""
        and err.count("\n") == 1
        and "--datasets" in err
        and "'twice'" in err
        and str(second) in err
    )
    assert not (tmp_path / "site").exists()


def _coopws_robots(stdout, unbuffered=False):
    """``coopws robots`` through the console script's ``run()``, stdout block-buffered as in a
    shell (or unbuffered: every print writes at once)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    command = [
        sys.executable,
        "-c",
        "import sys; sys.argv[1:] = ['robots']; from coopws.cli.main import run; run()",
    ]
    return subprocess.run(command, stdout=stdout, stderr=subprocess.PIPE, text=True, env=env)


@pytest.mark.parametrize(
    "error, status, says",
    [
        (
            OSError(errno.ENOSPC, "No space left on device", "/c/k.py"),
            1,
            "writing /c/k.py: No space left on device",
        ),
        (
            OSError(errno.EDQUOT, "Disk quota exceeded"),
            1,
            "writing the output: Disk quota exceeded",
        ),
        (PermissionError(errno.EACCES, "Permission denied", "/c"), None, None),
    ],
)
def test_a_write_short_of_room_is_one_line_and_any_other_os_error_is_not_hidden(
    monkeypatch, capsys, error, status, says
):
    from coopws.cli import main as cli_main

    def fails(args):
        raise error

    monkeypatch.setattr(cli_main.robots_verb, "cmd_robots", fails)
    if status is None:  # a bug or a setup fault: its traceback is what tells the cause
        with pytest.raises(PermissionError):
            cli_main.main(["robots"])
        return
    assert cli_main.main(["robots"]) == status
    assert capsys.readouterr().err == f"coopws: error: {says}\n"


def test_a_reader_that_stops_early_is_no_error():
    """``coopws robots | head -1``: a closed pipe at the last flush ends the command quietly."""
    read, write = os.pipe()
    os.close(read)
    try:
        done = _coopws_robots(write)
    finally:
        os.close(write)
    assert (done.returncode, done.stderr) == (0, "")


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
@pytest.mark.parametrize("unbuffered", [False, True])
def test_output_that_cannot_be_written_is_one_line_and_exit_1(unbuffered):
    with open("/dev/full", "w") as full:
        done = _coopws_robots(full, unbuffered)
    assert done.returncode == 1
    assert done.stderr == "coopws: error: writing the output: No space left on device\n"
