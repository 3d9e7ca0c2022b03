"""The dataset format: a declared schema per table and a format version in metadata.json."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from coopws import api
from coopws.errors import InputError
from coopws.study.config import parse_study
from coopws.study.dataset import load_dataset
from coopws.study.metadata import metadata
from coopws.study.run import precompute
from coopws.study.schema import FORMAT_VERSION, TABLES, conform, schema_problem

COOPWS = str(Path(sys.executable).with_name("coopws"))
TINY = {
    "name": "tiny",
    "robot1": "planar2",
    "samples": 300,
    "seed": 3,
    "delta": [1.606],
    "a": [0.406],
    "segments": ["2"],
    "lam": ["1/3"],
    "maps": {"resolution": 5, "cells": [{"delta": 1.606, "a": 0.406, "segment": "2"}]},
}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return precompute(parse_study(TINY), tmp_path_factory.mktemp("tiny"), quiet=True)


def test_every_table_is_written_as_declared(tiny):
    meta = json.loads((tiny / "metadata.json").read_text())
    assert meta["format_version"] == FORMAT_VERSION
    for name in TABLES:
        frame = pd.read_parquet(tiny / f"{name}.parquet")
        assert schema_problem(name, frame) is None, name
        assert list(frame.columns) == [c for c in TABLES[name] if c in frame.columns]


@pytest.mark.parametrize("version", [None, FORMAT_VERSION - 1, FORMAT_VERSION + 1, "2"])
def test_another_format_version_is_one_clear_line(tiny, tmp_path, version):
    copy = tmp_path / tiny.name
    copy.mkdir()
    for f in tiny.glob("*.*"):
        copy.joinpath(f.name).write_bytes(f.read_bytes())
    meta = json.loads((copy / "metadata.json").read_text())
    if version is None:
        del meta["format_version"]
    else:
        meta["format_version"] = version
    (copy / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(InputError) as err:
        load_dataset(copy)
    text = str(err.value)
    assert "\n" not in text and f"reads format_version {FORMAT_VERSION}" in text
    assert ("no format_version" if version is None else f"format_version {version!r}") in text
    proc = subprocess.run([COOPWS, "query", str(copy)], capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_a_table_off_its_schema_is_refused(tiny, tmp_path):
    frame = pd.read_parquet(tiny / "wf.parquet")
    with pytest.raises(RuntimeError, match="wf_se"):
        conform("wf", frame.drop(columns="wf_se"))
    with pytest.raises(RuntimeError, match="failed_paths"):
        conform("wf", frame.astype({"failed_paths": "float64"}))
    copy = tmp_path / tiny.name
    copy.mkdir()
    for f in tiny.glob("*.*"):
        copy.joinpath(f.name).write_bytes(f.read_bytes())
    frame.assign(extra=1).to_parquet(copy / "wf.parquet", index=False)
    with pytest.raises(InputError, match="wf.parquet: column 'extra' is not declared"):
        load_dataset(copy)


def test_an_empty_table_has_the_declared_columns():
    empty = conform("maps", pd.DataFrame({"plane": []}))
    assert schema_problem("maps", empty) is None and empty.empty


def test_api_measure_is_the_measure_verb():
    grasp = api.Grasp(1.606, 0.406, "2")
    record = api.measure("planar2", 2000, 2, grasp=grasp, lam=0.5)
    proc = subprocess.run(
        [COOPWS, "measure", "planar2", "--samples", "2000", "--seed", "2", "--delta", "1.606"]
        + ["--a", "0.406", "--segment", "2", "--lam", "0.5", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    printed = json.loads(proc.stdout)
    assert set(printed.pop("names")) == set(printed.pop("units")) - {"box"}  # labels the verb adds
    assert json.loads(json.dumps(record)) == printed
    alone = api.measure("planar2", 2000, 2)
    assert set(alone) == {"W1", "samples", "box", "failed_paths"}
    assert alone["W1"] == record["W1"]
    assert np.isfinite(record["omega"]["value"])


def test_metadata_sums_each_path_count_where_it_arises():
    """README, "Studies": failed paths are summed in metadata.json per place (robot 1, robot 2 for
    W∩ and for Wf, the maps), as are the singular paths and the retried targets. Chunk arrays
    with distinct sums, one chunk of each kind."""
    study = parse_study(TINY)
    data = {
        "m1": np.zeros(3, dtype=np.int64),
        "failed1": np.array([1, 0, 2]),  # 3
        "failed2": np.array([[[[5]]]]),  # (chunks, H, Y, D)
        "failed_f": np.array([[[[[[7]]]]]]),  # (chunks, H, Y, D, A, G)
        "singular1": np.array([0, 11, 0]),
        "singular2": np.array([[[[13]]]]),
        "singular_f": np.array([[[[[[17]]]]]]),
        "retried1": np.array([19]),
        "retried2": np.array([23]),
        "retried_f": np.array([29]),
        "paths": np.array([1000]),
        "seconds": np.array([0.5]),
    }
    maps = {
        "failed1": np.array([31, 0]),
        "failed_cells": np.array([[37], [0]]),
        "singular1": np.array([41, 0]),
        "singular_cells": np.array([[0], [43]]),
        "retried1": np.array([47]),
        "retried_cells": np.array([53]),
        "paths": np.array([100]),
        "seconds": np.array([0.25]),
    }
    meta = metadata(study, data, maps, 2.0, {"chunks": 2, "chunks_reused": 0})
    assert meta["failed_paths"] == {
        "robot1": 3,
        "robot2_wcap": 5,
        "robot2_wf": 7,
        "maps_robot1": 31,
        "maps_robot2": 37,
        "targets_retried": 19 + 23 + 29 + 47 + 53,
    }
    assert meta["singular_paths"] == {
        "robot1": 11,
        "robot2_wcap": 13,
        "robot2_wf": 17,
        "maps_robot1": 41,
        "maps_robot2": 43,
    }
    assert meta["targets_retried"] == {
        "robot1": 19,
        "robot2_wcap": 23,
        "robot2_wf": 29,
        "maps_robot1": 47,
        "maps_robot2": 53,
    }
    assert meta["paths"] == 1100 and meta["samples"] == 3
    assert meta["timings"] == {"wall_seconds": 2.0, "chunk_seconds": 0.75}
