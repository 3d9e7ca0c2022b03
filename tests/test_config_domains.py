"""Study configs: every field's domain, not only its type (coopws.study.config). A value that means
nothing is refused with one InputError line naming the field and the value; from the CLI, exit 2 and
nothing written."""

import copy

import pytest

from coopws.cli.main import main
from coopws.errors import InputError
from coopws.study.config import parse_study

BASE = {
    "name": "domains",
    "robot1": "puma3",
    "samples": 20,
    "seed": 1,
    "delta": [0.5, 1.0],
    "a": [0.25, 0.5],
    "segments": ["2", "3"],
    "lam": [0.0, "1/3", 1.0],
    "yaw2_deg": [90.0, 180.0],
    "maps": {"resolution": 3, "slices": ["x=0", "z=0"]},
}


def _with(path: str, value) -> dict:
    config = copy.deepcopy(BASE)
    *parents, key = path.split(".")
    table = config
    for p in parents:
        table = table[p]
    table[key] = value
    return config


# (field set, its value, the field named in the message, the value named in it)
RULES = [
    ("lam", [0.0, 1.5], "lam", "1.5"),  # a weight in [0, 1]
    ("lam", [-0.1, 0.5], "lam", "-0.1"),
    ("lam", ["1/3", 0.5, "1/3"], "lam", "0.333"),  # each weight once
    ("delta", [0.5, 1.0, 0.5], "delta", "0.5"),  # each grid value once
    ("delta", {"start": 0.5, "stop": 0.5, "num": 3}, "delta", "0.5"),
    ("a", [0.25, 0.25], "a", "0.25"),
    ("a", [0.5, 1.5], "a", "1.5"),  # a grasp position in [0, 1]
    ("yaw2_deg", [180.0, 180.0], "yaw2_deg", "180.0"),  # each yaw once
    ("segments", ["2", "2"], "segments", "'2'"),  # each segment once
    ("maps.slices", ["x=0", "x=0"], "maps.slices", "'x=0'"),  # each plane once
    ("maps.slices", ["x=1"], "maps.slices", "'x=1'"),
    ("maps.resolution", 1, "maps.resolution", "1"),
    ("samples", 1, "samples", "1"),
    ("seed", -1, "seed", "-1"),
    ("chunk_size", 0, "chunk_size", "0"),
    ("sampler", "grid", "sampler", "'grid'"),
    ("replicates", 2, "replicates", "2"),  # mc takes 1
    ("delta", {"start": 0.0, "stop": 1.0, "num": 0}, "delta.num", "0"),
    ("box", [[-0.1, 0.1], [-0.9, 0.9], [-0.9, 0.9]], "box", "-0.1"),  # must hold the workspace
    ("segments", ["1"], "segments", "'1'"),  # the PUMA's joint 1 has no segment
    # lengths in metres, finite and >= 0 (nan and inf would also leave no feasible cell: the
    # message shows which rule refused them)
    ("min_lever", -0.01, "min_lever", ">= 0 (metres) (got -0.01)"),
    ("min_lever", float("nan"), "min_lever", "finite number of metres >= 0 (got nan)"),
    ("min_lever", float("inf"), "min_lever", "finite number of metres >= 0 (got inf)"),
    ("min_lever", "0.05", "min_lever", "finite number of metres >= 0 (got '0.05')"),
    ("footprint_radius", -0.1, "footprint_radius", ">= 0 (metres) (got -0.1)"),
    ("footprint_radius", float("nan"), "footprint_radius", "finite number of metres >= 0"),
    ("footprint_radius", {"puma3": float("inf")}, "footprint_radius.puma3", "(got inf)"),
    ("footprint_radius", {"puma3": -0.2}, "footprint_radius.puma3", "(got -0.2)"),
    ("footprint_radius", {"ur5": 0.1}, "footprint_radius.ur5", "not an arm of the study"),
    # segment 3 of the PUMA is 0.0956 m long, 0.0203 m off joint 3's axis at most: no a leaves 5 cm
    ("min_lever", 0.05, "min_lever", "no a of the grid leaves segment 3"),
    ("footprint_radius", 0.6, "footprint_radius", "every δ of the grid overlaps"),  # δ <= 1 < 1.2
]


@pytest.mark.parametrize("field, value, named, shown", RULES)
def test_a_value_outside_its_domain_is_refused_naming_field_and_value(field, value, named, shown):
    parse_study(copy.deepcopy(BASE), "s.toml")  # the base config is fine
    with pytest.raises(InputError) as err:
        parse_study(_with(field, value), "s.toml")
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"s.toml: {named}"), message
    assert shown in message, message


def test_cli_refuses_a_bad_weight_with_exit_2_and_writes_nothing(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(
        'name = "s"\nrobot1 = "planar2"\nsamples = 20\ndelta = [1.0]\na = [0.5]\n'
        "lam = [0.5, 2.0]\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    assert main(["precompute", str(study), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lam" in err[0] and "2.0" in err[0], err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(
    "cell, named",
    [
        (
            {"delta": 1.0, "a": 0.05, "segment": "2"},
            "maps.cells[1].a",
        ),  # 0.022 m from joint 2's axis
        ({"delta": 0.5, "a": 0.5, "segment": "2"}, "maps.cells[1].delta"),  # the bases overlap
    ],
)
def test_an_infeasible_map_cell_is_refused(cell, named):
    """A map cell is drawn as asked: one the study marks infeasible is refused, naming the field."""
    config = {**copy.deepcopy(BASE), "min_lever": 0.03, "footprint_radius": 0.3, "delta": [1.0]}
    config["segments"] = ["2"]
    parse_study(config, "s.toml")  # the base config is fine
    config["maps"]["cells"] = [cell]
    with pytest.raises(InputError) as err:
        parse_study(config, "s.toml")
    assert str(err.value).startswith(f"s.toml: {named}"), str(err.value)


@pytest.mark.parametrize("line", ["min_lever = -0.05", "footprint_radius = nan"])
def test_cli_refuses_a_bad_length_with_exit_2_and_writes_nothing(tmp_path, capsys, line):
    study = tmp_path / "s.toml"
    study.write_text(
        f'name = "s"\nrobot1 = "planar2"\nsamples = 20\ndelta = [1.0]\na = [0.5]\nlam = [0.5]\n'
        f"{line}\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    assert main(["precompute", str(study), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    key, value = (v.strip() for v in line.split("="))
    assert len(err) == 1 and key in err[0] and value in err[0], err
    assert not out.exists() or not any(out.iterdir())


def test_the_smallest_values_of_each_domain_are_accepted():
    """The domains' edges are inside them (README, "Study-config reference"): a one-point grid
    (num = 1), samples = 2, seed = 0, chunk_size = 1, maps.resolution = 2, λ = 0 and 1, a = 0
    and 1."""
    config = {
        **copy.deepcopy(BASE),
        "delta": {"start": 0.7, "stop": 1.5, "num": 1},
        "a": [0.0, 1.0],
        "lam": [0.0, 1.0],
        "samples": 2,
        "seed": 0,
        "chunk_size": 1,
        "maps": {"resolution": 2, "slices": []},
    }
    study = parse_study(config, "s.toml")
    assert study.delta == (0.7,) and study.a == (0.0, 1.0) and study.lam == (0.0, 1.0)
    assert (study.samples, study.seed, study.chunk_size, study.map_resolution) == (2, 0, 1, 2)


@pytest.mark.parametrize("replicates, refused", [(1, True), (2, False)])
def test_a_sobol_study_needs_two_replicates(replicates, refused):
    """Sobol's standard error is the spread of the R replicate means: R = 1 has none."""
    config = {**copy.deepcopy(BASE), "sampler": "sobol", "replicates": replicates}
    if not refused:
        assert parse_study(config, "s.toml").replicates == 2
        return
    with pytest.raises(InputError) as err:
        parse_study(config, "s.toml")
    assert str(err.value).startswith("s.toml: replicates") and "(got 1)" in str(err.value)
