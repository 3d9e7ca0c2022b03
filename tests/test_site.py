"""The static report: built from three tiny studies and a coarse reachability map of a pose arm,
checked as files and in headless Chromium."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import sys
from html import unescape
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pandas as pd
import pytest

from coopws.model.robot_files import load_robot
from coopws.report.omega_pages import fmt
from coopws.report.site import build_site
from coopws.study.config import load_study
from coopws.study.reach import ReachConfig, reach_map
from coopws.study.run import precompute

from .support import CHROMIUM_ARGS, chromium_or_skip, without_systems

PLANAR = """
name = "planar2"
robot1 = "planar2"
yaw2_deg = 180.0
box = [[-2.0, 2.0], [-2.0, 2.0]]
samples = 400
seed = 1
sampler = "mc"
delta = { start = 0.01, stop = 4.0, num = 3 }
a = { start = 0.01, stop = 1.0, num = 3 }
segments = ["1", "2"]
lam = [0.0, "1/3", 1.0]
[maps]
resolution = 21
[[maps.cells]]
delta = 1.87
a = 1.0
segment = "1"
"""

PUMA = """
name = "puma"
robot1 = "puma3"
yaw2_deg = 180.0
box = [[-0.9, 0.9], [-0.9, 0.9], [-0.9, 0.9]]
samples = 200
seed = 1
sampler = "mc"
delta = { start = 0.0, stop = 1.8, num = 2 }
a = { start = 0.01, stop = 1.0, num = 2 }
segments = ["3"]
lam = [0.0, "1/3", 1.0]
[maps]
resolution = 11
slices = ["x=0", "y=0", "z=0"]
[[maps.cells]]
delta = 0.84
a = 0.5
segment = "3"
"""

ARMS = """
name = "arms"
robot1 = "ur5"
robot2 = ["ur5", "ur10"]
samples = 200
seed = 1
delta = { start = 0.3, stop = 1.2, num = 2 }
a = { start = 0.2, stop = 1.0, num = 2 }
segments = ["3", "tool"]
lam = [0.0, "1/3", 1.0]
[maps]
resolution = 9
slices = ["z=0"]
[[maps.cells]]
delta = 0.8
a = 0.5
segment = "3"
"""

URL_RE = re.compile(r"(?:https?:)?//[a-z0-9.-]+\.[a-z]{2,}", re.I)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    datasets = []
    for name, text in (("planar2", PLANAR), ("puma", PUMA), ("arms", ARMS)):
        cfg = root / f"{name}.toml"
        cfg.write_text(text)
        datasets.append(precompute(load_study(cfg), root / "datasets", quiet=True))
    # a coarse map (about 100 voxels solved, 4 poses each) beside the studies: the site tells it
    # by its metadata's kind
    reach = reach_map(ReachConfig(load_robot("ur5-pose"), 0.3, 4), root / "datasets", quiet=True)
    out1, out2 = (
        build_site([root / "datasets"], root / "public1"),
        build_site([*datasets, reach], root / "public2"),
    )
    return {"root": root, "datasets": datasets, "reach": reach, "out": out1, "again": out2}


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        for key, value in attrs:
            if key in ("href", "src") and value is not None:
                self.refs.append(value)
            if key == "id":
                self.ids.add(value)


def _pages(out: Path) -> list[Path]:
    return sorted(out.glob("*.html"))


def _spec(html: str, fid: str) -> dict:
    """A figure's plotly spec (data, layout, config), stored as JSON beside its div."""
    import json

    m = re.search(
        rf'<script type="application/json" class="plot-spec" data-fig="{fid}">(.*?)</script>',
        html,
        re.S,
    )
    return json.loads(m.group(1))


def _arrays(value):
    """Every list of numbers and every binary-encoded array ({dtype, bdata}) inside a spec."""
    if isinstance(value, dict):
        if "bdata" in value:
            yield value
        else:
            for v in value.values():
                yield from _arrays(v)
    elif isinstance(value, list):
        if value and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            yield value
        for v in value:
            yield from _arrays(v)


def test_pages_exist(site):
    names = {p.name for p in _pages(site["out"])}
    assert {
        "index.html",
        "robot-planar2.html",
        "robot-puma3.html",
        "planar2-maps.html",
        "planar2-omega.html",
        "planar2-measures.html",
        "planar2-method.html",
        "puma-maps.html",
        "puma-omega.html",
        "robot-ur5.html",
        "robot-ur10.html",
        "arms-helpers.html",
        "arms-omega.html",
        "reach-ur5-pose.html",
        "robot-ur5-pose.html",
    } <= names
    assert "planar2-helpers.html" not in names  # one helper: nothing to compare
    assert (site["out"] / "assets" / "plotly.min.js").stat().st_size > 1_000_000
    # the full bundle and the 2D one (pages whose figures drawn on scrolling are all 2D)
    assert {p.name for p in (site["out"] / "assets").glob("plotly*.js")} == {
        "plotly.min.js",
        "plotly-cartesian.min.js",
    }


def test_the_2d_bundle_is_the_full_bundles_version_and_drawn_where_it_can(site):
    """site_templates/plotly-cartesian.min.js (npm's plotly.js-cartesian-dist-min) is the plotly.js
    of the installed plotly package: a plotly upgrade that moves plotly.js needs it replaced."""
    from plotly.offline import get_plotlyjs_version

    head = (site["out"] / "assets" / "plotly-cartesian.min.js").read_text(encoding="utf-8")[:200]
    assert f"plotly.js (cartesian - minified) v{get_plotlyjs_version()}" in head
    out = site["out"]
    for name, bundle in (
        ("puma-maps.html", "plotly-cartesian.min.js"),  # its 3D figures are drawn on a click
        ("planar2-omega.html", "plotly-cartesian.min.js"),
        ("robot-puma3.html", "plotly.min.js"),  # a 3D figure drawn on scrolling
        ("reach-ur5-pose.html", "plotly.min.js"),
    ):
        assert f'<script src="assets/{bundle}"' in (out / name).read_text(encoding="utf-8"), name


def test_every_internal_link_and_asset_resolves(site):
    out = site["out"]
    for page in _pages(out):
        parser = _Refs()
        parser.feed(page.read_text(encoding="utf-8"))
        assert parser.refs, page
        for ref in parser.refs:
            parsed = urlparse(ref)
            assert not parsed.scheme and not parsed.netloc, f"{page.name}: non-relative link {ref}"
            if parsed.path:
                target = (page.parent / unquote(parsed.path)).resolve()
                assert target.is_file(), f"{page.name}: {ref} does not resolve"
                assert out.resolve() in target.parents, f"{page.name}: {ref} leaves the site"
            if parsed.fragment and not parsed.path:
                assert parsed.fragment in parser.ids, f"{page.name}: dangling #{parsed.fragment}"


def test_no_external_url_in_pages_or_own_assets(site):
    out = site["out"]
    texts = [*_pages(out), out / "assets" / "style.css", out / "assets" / "lambda.js"]
    for path in texts:
        text = path.read_text(encoding="utf-8")
        assert not URL_RE.findall(text), f"{path.name}: {URL_RE.findall(text)[:3]}"
        assert "plot.ly" not in text and "plotly.com" not in text, path.name


def test_every_figure_has_its_data_beside_it(site):
    out = site["out"]
    for page in _pages(out):
        html = page.read_text(encoding="utf-8")
        for fid in re.findall(r'<figure class="plot" id="fig-([^"]+)"', html):
            assert (out / "data" / f"{fid}.csv").is_file() and (
                out / "data" / f"{fid}.parquet"
            ).is_file(), fid


def test_content(site):
    out = site["out"]
    maps = (out / "planar2-maps.html").read_text(encoding="utf-8")
    assert "coopws view planar2 %{x:.6g} %{y:.6g} --delta 1.87 --a 1 --segment 1 --yaw2 180" in maps
    assert "real, outside limits" in maps
    puma = (out / "puma-maps.html").read_text(encoding="utf-8")
    assert "coopws view puma3 0 %{x:.6g} %{y:.6g}" in puma  # the x=0 slice: x fixed, (y, z) hovered
    assert "puma-slices3d-w1" in puma
    measures = (out / "planar2-measures.html").read_text(encoding="utf-8")
    assert "Table 2" in measures and "(exact |W1|)" in measures
    omega = (out / "planar2-omega.html").read_text(encoding="utf-8")
    assert omega.count('class="lam-slider"') == 4  # 2 segments × (held, pairs)
    method = (out / "puma-method.html").read_text(encoding="utf-8")
    assert "total degree" in method and "coopws precompute precompute/puma.toml" in method
    # the IK's start: a sample grown by monodromy to the most solutions a 3-joint arm has
    assert "has at most (4), so the set is complete" in _text(method)
    assert "tracked 0 paths" not in _text(method)
    ur5 = (out / "robot-ur5.html").read_text(encoding="utf-8")
    assert (
        "robot-ur5-picture" in ur5 and "meshes of its URDF" in ur5
    )  # example-robot-data's meshes (coopws[arms])
    assert all(f"segment {label} (body" in ur5 for label in ("1", "2", "3", "tool"))
    assert "stick figure" in (out / "robot-puma3.html").read_text(encoding="utf-8")
    arms = (out / "arms-maps.html").read_text(encoding="utf-8")
    assert "--segment 3 --yaw2 180 --robot2 ur10" in arms and "robot 2 = ur10" in arms


# ---- the pose pages ---------------------------------------------------------------------------
def _text(html: str) -> str:
    """A page's visible text: tags and figure specs dropped, whitespace runs made one space."""
    html = re.sub(r"<script.*?</script>", " ", html, flags=re.S)
    return re.sub(r"\s+", " ", unescape(re.sub(r"<[^>]+>", " ", html)))


def test_reach_page_is_linked_and_states_w1_both_counts_and_volumes(site):
    import json

    out = site["out"]
    meta = json.loads((site["reach"] / "metadata.json").read_text())
    f = meta["figures"]
    index = (out / "index.html").read_text(encoding="utf-8")
    assert index.count('href="reach-ur5-pose.html"') >= 2  # the nav and the maps' table
    page = _text((out / "reach-ur5-pose.html").read_text(encoding="utf-8"))
    for value in (
        fmt(f["w1_m3"], f["w1_se_m3"]),
        fmt(f["w1_postures_m3"], f["w1_postures_se_m3"]),
        f"{f['reachable_volume_m3']:.4g}",
        f"{f['dexterous_volume_m3']:.4g}",
    ):
        assert value in page, value
        assert value in _text(index), value
    assert f["w1_m3"] > 0 and f"ratio m / postures {f['w1_m3'] / f['w1_postures_m3']:.4g}" in page
    assert "every posture has 64 in-limit joint-angle representatives" in page  # ±360° joints
    assert "dexterous: all K = 4 sampled poses of the voxel reached" in page
    assert "K = 4 poses" in page and "voxels of 0.3 m" in page
    assert "joint limits only (no collisions)" in page and "no self-collision" in page
    assert f"failed paths (after the retries) {f['failed_paths']}" in page
    assert f["poses_culled"] > 0
    assert (
        f"poses proven out of reach (m = 0, not tracked: model.reach_bound) {f['poses_culled']}"
        in page
    )
    assert "coopws reach ur5-pose --voxel 0.3 --orientations 4 --seed 0" in page


def test_reach_page_says_how_its_system_was_solved(site):
    """The map's metadata keeps the system it ran and its start (a UR5: 8 solutions, grown from one
    witness by monodromy, p* the best of the witness points tried); its page says so."""
    import json

    from coopws.numerics.pose_systems import pose_system
    from coopws.numerics.solve import solver_for

    meta = json.loads((site["reach"] / "metadata.json").read_text())
    (system,) = meta["systems"]
    solver = solver_for(pose_system(load_robot("ur5-pose")), meta["seed"], long_run=True)
    st = system["start_stats"]
    assert system["name"] == solver.system.name and system["start_solutions"] == 8
    assert st["start_candidate_costs"] == solver.start.stats["start_candidate_costs"]
    page = _text((site["out"] / "reach-ur5-pose.html").read_text(encoding="utf-8"))
    assert "Polynomial system" in page and "Start-solve statistics" in page
    own = pose_system(load_robot("ur5-pose"))  # its equations name the arm's numbers k_0, k_1, …
    assert own.coefficients and system["coefficients"] == dict(own.coefficients)
    assert f"The arm's numbers in them: {own.coefficients[0][0]} = " in page
    grew = f"grew 8 start solutions from 1 witness solution by {st['monodromy_loops']} monodromy"
    assert grew in page
    assert "more random points and kept, as p*, the point whose paths to" in page


def test_a_map_written_before_maps_kept_their_system_still_has_its_page(site, tmp_path):
    """A map whose metadata has no "systems" (written by an older coopws): its page, without the
    system's section."""
    old = without_systems(site["reach"], tmp_path)
    page = _text((build_site([old], tmp_path / "public") / "reach-ur5-pose.html").read_text())
    assert "reachability map" in page and "Start-solve statistics" not in page


def test_reach_page_draws_three_slices_of_each_map_and_a_light_3d_view(site):
    out = site["out"]
    html = (out / "reach-ur5-pose.html").read_text(encoding="utf-8")
    table = pd.read_parquet(site["reach"] / "reach.parquet")
    for column in ("reach-fraction", "mean-postures"):
        for axis in "xyz":
            spec = _spec(html, f"reach-ur5-pose-{column}-{axis}")
            assert spec["data"][0]["type"] == "heatmap"
            # the layer drawn is the one nearest the plane, its values the table's
            layer = pd.read_csv(out / "data" / f"reach-ur5-pose-{column}-{axis}.csv")
            nearest = np.abs(table[axis].unique()).min()
            assert np.allclose(np.abs(layer[axis]), nearest)
            assert len(layer) == np.isclose(table[axis], layer[axis].iloc[0]).sum()
    spec = _spec(html, "reach-ur5-pose-3d")
    assert spec["data"][0]["type"] == "scatter3d"
    shown = pd.read_csv(out / "data" / "reach-ur5-pose-3d.csv")
    reached = (table["reach_fraction"] > 0).sum()
    assert 0 < len(shown) == min(reached, 3000)  # a small map: every reached voxel
    assert f"({len(shown)} markers" in html


def test_pose_robot_page_states_task_limits_tool_frame_and_source(site):
    out = site["out"]
    page = _text((out / "robot-ur5-pose.html").read_text(encoding="utf-8"))
    robot = load_robot("ur5-pose")
    assert "task = pose" in page and "tool frame at q = 0" in page
    assert page.count("[-360, 360]") == 6
    assert robot.source.split(":")[0] in page  # provenance
    assert "stick figure" in page and "segment 1 (body" not in page  # no grasp segments
    assert 'href="reach-ur5-pose.html"' in (out / "robot-ur5-pose.html").read_text()


def test_a_site_of_studies_alone_has_no_pose_pages(site, tmp_path):
    out = build_site(site["datasets"], tmp_path / "public")
    names = {p.name for p in _pages(out)}
    assert "index.html" in names and "planar2-maps.html" in names
    assert not {n for n in names if n.startswith("reach-") or "pose" in n}
    assert "reach-" not in (out / "index.html").read_text(encoding="utf-8")


def test_helpers_page_ranks_the_helpers_on_one_colour_scale(site):
    """Per segment: a ranking table (m_f optimum, n_pairs beside it) in the optimum table's order,
    and the helpers' Ω maps in rank order, all with the same fixed colour range."""

    from coopws.study.dataset import load_dataset

    tables = next(ds.tables for ds in map(load_dataset, site["datasets"]) if ds.name == "arms")
    html = (site["out"] / "arms-helpers.html").read_text(encoding="utf-8")
    opt = tables["optimum"]
    for seg in ("3", "tool"):
        held = opt[
            (opt["count"] == "held") & (opt["segment"] == seg) & np.isclose(opt["lam"], 1 / 3)
        ]
        order = held.sort_values("helper_rank")["robot2"].tolist()
        assert sorted(order) == ["ur10", "ur5"]
        fids = re.findall(rf'id="fig-(arms-helpers-seg{seg}-r2[a-z0-9]+)"', html)
        assert [f.rsplit("-r2", 1)[1] for f in fids] == order
        ranges = set()
        for fid in fids:
            fig = _spec(html, fid)["data"]
            ranges.add((fig[0]["zmin"], fig[0]["zmax"], fig[0]["zauto"]))
        assert len(ranges) == 1 and not ranges.pop()[2]
        rows = pd.read_csv(site["out"] / "data" / f"arms-helpers-seg{seg}.csv")
        assert {"helper_rank", "omega", "omega_pairs", "helper_rank_pairs"} <= set(rows.columns)


def test_method_pages_round_their_statistics(site):
    """Seconds and mean steps to a few digits in the page (the data files beside keep every
    digit)."""
    for path in site["out"].glob("*-method.html"):
        cells = re.findall(r"<td>([^<]*)</td>", path.read_text(encoding="utf-8"))
        long_numbers = [c for c in cells if re.fullmatch(r"-?\d*\.\d{6,}(e[-+]\d+)?", c)]
        assert long_numbers == [], f"{path.name}: {long_numbers[:3]}"


def test_two_builds_are_byte_identical(site):
    a, b = site["out"], site["again"]
    files_a = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    files_b = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert files_a == files_b
    for rel in files_a:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


def test_rebuild_replaces_a_site_but_never_a_foreign_directory(site, tmp_path):
    from coopws.errors import InputError

    # an earlier site is replaced whole
    rebuilt = build_site([*site["datasets"], site["reach"]], site["again"])
    assert (rebuilt / "index.html").read_bytes() == (site["out"] / "index.html").read_bytes()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="not a coopws site"):
        build_site(site["datasets"], foreign)
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]


def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "coopws.cli.main",
        "site",
        "--datasets",
        str(tmp_path / "missing"),
        "--out",
        str(tmp_path / "o"),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--datasets" in proc.stderr
    (tmp_path / "empty").mkdir()
    cmd[5] = str(tmp_path / "empty")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 2 and "no finished coopws dataset" in proc.stderr


# ---- in a real browser -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def browser():
    executable = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        yield b
        b.close()


class _Tab:
    """A browser page that visit after visit navigates, as a reader's tab does, with each visit's
    console errors and requests outside the site: a new page per visit starts a renderer and
    compiles plotly.js again (about 1 s of a page's 1.3 here)."""

    def __init__(self, browser):
        self.page = browser.new_page(viewport={"width": 1400, "height": 1000})
        self.errors, self.outside, self.root = [], [], ""
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda exc: self.errors.append(str(exc)))
        self.page.on("request", self._request)

    def _request(self, req):
        if not req.url.startswith(self.root + "/") and not req.url.startswith("data:"):
            self.outside.append(req.url)

    def open(self, page_path: Path, site_root: Path):
        self.errors, self.outside = [], []
        self.root = site_root.resolve().as_uri()
        self.page.goto(page_path.resolve().as_uri(), wait_until="load")
        return self.page, self.errors, self.outside


def _open(browser, page_path: Path, site_root: Path):
    """A new page at ``page_path``, its console errors and its requests outside ``site_root``."""
    return _Tab(browser).open(page_path, site_root)


RENDERED = """() => Array.from(document.querySelectorAll('.plotly-graph-div')).map(d =>
    [d.id, !!(d.querySelector('.main-svg')
              && (d.querySelector(
                      '.plot .trace, .plot path, .heatmaplayer image, .contourlayer path')
                  || d.querySelector('canvas')))])"""


def _scroll_through(page) -> None:
    """Scroll to each plot in turn until it is drawn, as a reader would, clicking each 3D
    figure's static preview to draw its scene."""
    for fid in page.evaluate(
        "() => Array.from(document.querySelectorAll('.plotly-graph-div')).map(d => d.id)"
    ):
        page.eval_on_selector(f"#{fid}", "d => d.scrollIntoView({block: 'center'})")
        if page.query_selector(f"#{fid} .plot-preview"):
            page.click(f"#{fid} .plot-preview")
        page.wait_for_function(
            f"() => document.getElementById('{fid}').querySelector('.main-svg')", timeout=30000
        )


@pytest.mark.browser
def test_plots_below_the_fold_are_drawn_when_scrolled_to(site, browser):
    """At load only the first screen's plots are drawn; a plot further down is drawn when it is
    scrolled to (plots.js, IntersectionObserver), from the spec beside its div."""
    out = site["out"]
    page, errors, outside = _open(browser, out / "puma-maps.html", out)
    drawn = (
        "() => Array.from(document.querySelectorAll('.plotly-graph-div'))"
        ".map(d => !!d.querySelector('.main-svg'))"
    )
    at_load = page.evaluate(drawn)
    assert at_load[0] and not at_load[-1] and sum(at_load) < len(at_load), at_load
    last = page.evaluate(  # the last plot drawn on scrolling (not a 3D figure's preview)
        "() => Array.from(document.querySelectorAll('.plotly-graph-div:not([data-preview])'))"
        ".pop().id"
    )
    page.eval_on_selector(f"#{last}", "d => d.scrollIntoView()")
    page.wait_for_function(f"() => document.getElementById('{last}').querySelector('.main-svg')")
    assert errors == [] and outside == []
    page.close()


@pytest.mark.browser
def test_a_3d_figure_shows_its_preview_and_draws_its_scene_on_a_click(site, browser):
    """The maps page's 3D figures (the slices in one scene, the samples) show a static picture
    made at build time, with no WebGL, until clicked; a click draws the interactive scene."""
    out = site["out"]
    page, errors, outside = _open(browser, out / "puma-maps.html", out)
    ids = page.evaluate(
        "() => Array.from(document.querySelectorAll('.plotly-graph-div[data-preview]'))"
        ".map(d => d.id)"
    )
    assert {"puma-slices3d-w1", "puma-samples"} <= set(ids), ids
    for fid in ids:
        png = out / "data" / f"{fid}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        page.eval_on_selector(f"#{fid}", "d => d.scrollIntoView({block: 'center'})")
        page.wait_for_function(
            f"() => (i => i.complete && i.naturalWidth > 0)("
            f"document.querySelector('#{fid} .plot-preview img'))"
        )
        assert page.evaluate(f"() => document.querySelectorAll('#{fid} canvas').length") == 0
    fid = ids[0]
    page.click(f"#{fid} .plot-preview")
    page.wait_for_function(f"() => document.querySelector('#{fid} .main-svg')")
    page.wait_for_function(f"() => document.querySelectorAll('#{fid} canvas').length > 0")
    assert page.evaluate(f"() => document.querySelector('#{fid} .plot-preview')") is None
    assert errors == [] and outside == []
    page.close()


def test_figure_data_is_binary_and_compact(site):
    """Figure arrays are plotly's base64 typed arrays, not JSON number lists; counts are stored as
    integers or float32 (NaN marks a cell drawn by another trace), never float64."""
    out = site["out"]
    for path in _pages(out):
        html = path.read_text(encoding="utf-8")
        assert "Plotly.newPlot(" not in html  # drawn by assets/plots.js from the specs
        for fid in re.findall(r'class="plot-spec" data-fig="([^"]+)"', html):
            spec = _spec(html, fid)
            lists = [a for a in _arrays(spec["data"]) if isinstance(a, list) and len(a) > 40]
            assert not lists, (path.name, fid, len(lists[0]))
            if "-map-" in fid:
                dtypes = {a["dtype"] for a in _arrays(spec["data"]) if isinstance(a, dict)}
                heat = [tr for tr in spec["data"] if tr["type"] == "heatmap"]
                assert all(tr["z"]["dtype"] in ("f4", "i1", "u1", "i2", "u2") for tr in heat), (
                    dtypes
                )


def test_a_page_over_the_limit_says_why(site, tmp_path, monkeypatch):
    from coopws.report import site as site_module

    monkeypatch.setattr(site_module, "PAGE_LIMIT", 50_000)
    out = build_site(site["datasets"], tmp_path / "public")
    heavy = (out / "puma-maps.html").read_text(encoding="utf-8")
    assert re.search(r'<p class="note">This page is [\d.]+ MB: the data of its \d+ figures', heavy)
    assert "This page is" not in (out / "puma-method.html").read_text(encoding="utf-8")
    assert "This page is" not in (site["out"] / "puma-maps.html").read_text(encoding="utf-8")


CUT_TABLES = """() => Array.from(document.querySelectorAll('.table'))
    .filter(d => d.scrollWidth > d.clientWidth)
    .map(d => (d.querySelector('caption') || {}).textContent)"""


@pytest.fixture(scope="module")
def visits(site, browser):
    """Every page opened once at 1400 px, as a reader would: the tables wider than their column at
    load, then, scrolled through, which plots drew, the WebGL canvases, the console errors and the
    requests outside the site."""
    out, seen, tab = site["out"], {}, _Tab(browser)
    for path in _pages(out):
        page, errors, outside = tab.open(path, out)
        cut = page.evaluate(CUT_TABLES)
        _scroll_through(page)  # plots are drawn when scrolled to
        seen[path.name] = dict(
            cut=cut,
            rendered=page.evaluate(RENDERED),
            canvases=page.evaluate(
                "() => document.querySelectorAll('.plotly-graph-div canvas').length"
            ),
            errors=list(errors),
            outside=list(outside),
            divs=len(re.findall(r'class="plotly-graph-div"', path.read_text(encoding="utf-8"))),
        )
    tab.page.close()
    return seen


@pytest.mark.browser
def test_a_tab_reports_each_visits_own_errors_and_outside_requests(browser, tmp_path):
    """What ``visits`` relies on: a visit's console errors and requests outside the site are its
    own, not those of the page the tab showed before."""
    (tmp_path / "bad.html").write_text(
        '<img src="https://example.invalid/x.png"><script>throw new Error("broken")</script>'
    )
    (tmp_path / "good.html").write_text("<p>fine</p>")
    tab = _Tab(browser)
    _, errors, outside = tab.open(tmp_path / "bad.html", tmp_path)
    tab.page.wait_for_timeout(200)
    assert any("broken" in e for e in errors) and outside == ["https://example.invalid/x.png"]
    _, errors, outside = tab.open(tmp_path / "good.html", tmp_path)
    assert errors == [] and outside == []
    tab.page.close()


@pytest.mark.browser
def test_every_page_renders_offline_without_errors(visits):
    for name, v in visits.items():
        rendered = v["rendered"]
        assert all(ok for _, ok in rendered), (
            f"{name}: not rendered {[i for i, ok in rendered if not ok]}"
        )
        assert len(rendered) == v["divs"]
        if name.endswith("-maps.html") or name.startswith(("robot-puma", "reach-")):
            assert v["canvases"] > 0 or "planar2" in name, name  # the 3D scenes drew with WebGL
        assert v["errors"] == [], f"{name}: console errors {v['errors'][:3]}"
        assert v["outside"] == [], f"{name}: requests outside the site {v['outside'][:3]}"


@pytest.mark.browser
def test_no_table_is_cut_off_at_the_usual_width(visits):
    """At 1400 px every table shows all its columns (the helpers' ranking beside its maps, the start
    solves' statistics); a narrower window scrolls them."""
    cut = [f"{name}: {caption}" for name, v in visits.items() for caption in v["cut"]]
    assert cut == [], "tables wider than their column:\n" + "\n".join(cut)


@pytest.mark.browser
def test_lambda_slider_recomputes_contour_and_optimum(site, browser):
    out = site["out"]
    page, errors, outside = _open(browser, out / "planar2-omega.html", out)
    page.wait_for_function(
        "() => document.querySelector('[data-role=optimum]').textContent.length > 0"
    )
    fid = page.evaluate("() => document.querySelector('.lambda-control').dataset.fig")
    box = f'.lambda-control[data-fig="{fid}"]'
    z_before = page.evaluate(f"() => JSON.stringify(document.getElementById('{fid}').data[0].z)")
    text_before = page.text_content(f"{box} [data-role=optimum]")
    assert "Ω" in text_before and re.search(r"\(\d+ cells? tied\)", text_before)  # λ = 1/3 stored
    out_dir = site["root"]
    page.screenshot(path=str(out_dir / "omega.png"), full_page=True)
    seen = set()
    for value in (0, 300, 45):  # λ = 0, 1 (stored) and 0.15 (recomputed only)
        page.eval_on_selector(
            f"{box} .lam-slider",
            "(el, v) => { el.value = v; el.dispatchEvent(new Event('input')); }",
            value,
        )
        z = page.evaluate(f"() => JSON.stringify(document.getElementById('{fid}').data[0].z)")
        text = page.text_content(f"{box} [data-role=optimum]")
        assert z != z_before
        assert page.text_content(f"{box} .lam-value") == f"{value / 300:.3f}"
        seen.add(text)
    assert text_before not in seen and len(seen) == 3
    assert "stored λ only" in text
    page.screenshot(path=str(out_dir / "omega-lam015.png"), full_page=True)
    shots = Path(__file__).resolve().parent.parent / "test-output"
    shots.mkdir(exist_ok=True)
    shutil.copyfile(out_dir / "omega.png", shots / "site-omega.png")
    index, errs, _ = _open(browser, out / "index.html", out)
    index.screenshot(path=str(shots / "site-index.png"), full_page=True)
    assert errors == [] and errs == [] and outside == []
    page.close()
    index.close()


def test_failed_and_singular_paths_are_counted_and_marked_on_every_map(site):
    """The planar grid holds the origin (singular: l1 = l2), the PUMA's x = 0 and y = 0 slices the z
    axis (no finite solution there: m = 0, no failed path). Retries are counted wherever they happen
    (maps too); every map marks those points in their own colour with their number in the legend;
    the method page lists them per table."""
    from coopws.study.dataset import load_dataset

    out = site["out"]
    for directory in site["datasets"]:
        ds = load_dataset(directory)
        meta, tables = ds.meta, ds.tables
        maps, study = tables["maps"], meta["study"]
        failed, singular, retried = (
            meta["failed_paths"],
            meta["singular_paths"],
            meta["targets_retried"],
        )
        assert failed["targets_retried"] == sum(retried.values())
        assert retried["maps_robot1"] > 0  # the maps' own retries, once missing from the total
        w1 = maps[maps["kind"] == "W1"]
        assert (
            failed["maps_robot1"] == w1["failed_paths"].sum()
            and singular["maps_robot1"] == w1["singular_paths"].sum()
        )
        if study == "planar2":
            origin = w1[(w1["x"] == 0) & (w1["y"] == 0)]
            assert origin["singular_paths"].tolist() == [2] and origin["failed_paths"].tolist() == [
                0
            ]
            assert failed["maps_robot1"] == 0 and singular["maps_robot1"] == 2
        elif study == "puma":
            axis = w1[
                (w1["x"].abs() < 1e-12) & (w1["y"].abs() < 1e-12)
            ]  # linspace's 0 is 1e-16 off
            assert (axis["failed_paths"] == 0).all() and (axis["m1"] == 0).all()
            assert len(axis) == 11 * 2 + 1  # x=0, y=0 slices and z=0's centre
        html = (out / f"{study}-maps.html").read_text(encoding="utf-8")
        marked = 0
        for (kind, cell, plane), frame in maps.groupby(["kind", "cell", "plane"]):
            n_failed = int((frame["failed_paths"] > 0).sum())
            n_singular = int(((frame["singular_paths"] > 0) & (frame["failed_paths"] == 0)).sum())
            marked += n_failed + n_singular
            for label, n in (("failed path", n_failed), ("singular endpoint", n_singular)):
                assert (f'"{label}: {n} points"' in html) == (n > 0), (
                    study,
                    kind,
                    cell,
                    plane,
                    label,
                    n,
                )
        assert marked > 0 or study != "planar2"  # the planar origin is marked
        method = (out / f"{study}-method.html").read_text(encoding="utf-8")
        assert (
            "singular endpoints" in method
            and "targets retried" in method
            and "robot 2 on the map grids" in method
        )


def _fmt(v: float, n: int) -> str:
    return f"{v:.{n}f}"


@pytest.mark.browser
def test_every_lambda_slider_plots_the_stored_omega_and_the_formula(site, browser):
    """Every slider: at the stored λ = 0, 1/3, 1 the plotted z is the dataset's Ω and the text its
    optimum; at λ = 0.15 z is (1 − λ)|Wf| + λ(|W1| − |W∩|) from the wf and wcap tables, and the
    optimum shown is that grid's argmax."""
    from coopws.study.dataset import load_dataset

    out = site["out"]
    tables = {ds.name: ds.tables for ds in map(load_dataset, site["datasets"])}
    checked = 0
    for study, t in tables.items():
        page, errors, _ = _open(browser, out / f"{study}-omega.html", out)
        page.wait_for_function(
            "() => Array.from(document.querySelectorAll('[data-role=optimum]'))"
            ".every(e => e.textContent.length > 0)"
        )
        fids = page.evaluate(
            "() => Array.from(document.querySelectorAll('.lambda-control')).map(e => e.dataset.fig)"
        )
        helpers = list(dict.fromkeys(t["wf"]["robot2"]))
        assert len(fids) == 2 * t["wf"]["segment"].nunique() * len(
            helpers
        )  # (held, pairs) x segments x helpers
        for fid in fids:
            count, seg, slug = re.fullmatch(
                rf"{study}-omega-(held|pairs)-seg(.+?)(?:-r2(.+))?", fid
            ).groups()
            helper = slug or helpers[0]
            t = {
                name: frame[frame["robot2"] == helper] if "robot2" in frame else frame
                for name, frame in tables[study].items()
            }
            col = "wf" if count == "held" else "wf_pairs"
            box = f'.lambda-control[data-fig="{fid}"]'
            for value in (0, 100, 300, 45):
                lam = value / 300
                page.eval_on_selector(
                    f"{box} .lam-slider",
                    "(el, v) => { el.value = v; el.dispatchEvent(new Event('input')); }",
                    value,
                )
                trace = page.evaluate(
                    f"() => {{ const t = document.getElementById('{fid}').data[0]; "
                    "return [t.x, t.y, t.z]; }"
                )
                deltas, avals, z = (
                    np.array(trace[0]),
                    np.array(trace[1]),
                    np.array(trace[2], dtype=float),
                )
                opt = page.eval_on_selector(
                    f"{box} [data-role=optimum]",
                    "e => [e.textContent, +e.dataset.delta, +e.dataset.a]",
                )
                if value != 45:
                    om = t["omega"][
                        (t["omega"]["count"] == count)
                        & (t["omega"]["segment"] == seg)
                        & np.isclose(t["omega"]["lam"], lam, atol=1e-9)
                    ]
                    expected = (
                        om.pivot(index="a", columns="delta", values="omega")
                        .loc[avals, deltas]
                        .to_numpy()
                    )
                    best = t["optimum"][
                        (t["optimum"]["count"] == count)
                        & (t["optimum"]["segment"] == seg)
                        & np.isclose(t["optimum"]["lam"], lam, atol=1e-9)
                    ].iloc[0]
                    text = (
                        f"optimum δ* = {_fmt(best['delta'], 4)}, a* = {_fmt(best['a'], 4)}, "
                        f"Ω = {_fmt(best['omega'], 4)}"
                        f" ± {_fmt(best['omega_se'], 3)} ({best['n_tied']} "
                        f"{'cell' if best['n_tied'] == 1 else 'cells'} tied)"
                    )
                else:
                    wf = t["wf"][t["wf"]["segment"] == seg].pivot(
                        index="a", columns="delta", values=col
                    )
                    cap = t["wcap"].set_index("delta")
                    expected = (1 - lam) * wf.loc[avals, deltas].to_numpy() + lam * (
                        cap["W1"] - cap["wcap"]
                    ).loc[deltas].to_numpy()
                    k, d = np.unravel_index(np.argmax(expected), expected.shape)
                    best = {"delta": deltas[d], "a": avals[k], "omega": expected[k, d]}
                    text = (
                        f"optimum δ* = {_fmt(best['delta'], 4)}, a* = {_fmt(best['a'], 4)}, "
                        f"Ω = {_fmt(best['omega'], 4)} (ties are computed at the stored λ only)"
                    )
                np.testing.assert_allclose(
                    z, expected, rtol=0, atol=1e-9, err_msg=f"{fid} λ = {lam}"
                )
                assert opt == [text, best["delta"], best["a"]], (fid, lam)
                checked += 1
        assert errors == []
        page.close()
    assert checked == 4 * sum(
        2 * t["wf"]["segment"].nunique() * t["wf"]["robot2"].nunique() for t in tables.values()
    )


def test_a_preview_draws_the_surfaces_and_markers_in_their_colours():
    """preview_png: a plane of count 1 (red on its scale) fills the image's centre, a marker over
    it shows in its own colour, and figures with traces it cannot draw get no preview."""
    import io

    import plotly.graph_objects as go
    from PIL import Image

    from coopws.report.preview import preview_png, previewable

    g = np.linspace(-1.0, 1.0, 5)
    X, Y = np.meshgrid(g, g)
    scale = [[0, "#ffffff"], [0.5, "#ffffff"], [0.5, "#ff0000"], [1, "#ff0000"]]
    plane = go.Surface(
        x=X, y=Y, z=0 * X, surfacecolor=0 * X + 1, cmin=-0.5, cmax=1.5, colorscale=scale
    )
    fig = go.Figure(
        [
            plane,
            go.Scatter3d(
                x=[0.5], y=[-0.5], z=[0.0], mode="markers", marker=dict(size=20, color="#0000ff")
            ),
        ]
    )
    png = preview_png(fig, 200, 160)
    assert png == preview_png(fig, 200, 160)  # the same bytes every build
    image = Image.open(io.BytesIO(png)).convert("RGB")
    assert image.size == (200, 160)
    colours = {image.getpixel((x, y)) for x in range(0, 200, 4) for y in range(0, 160, 4)}
    assert image.getpixel((100, 80)) == (255, 0, 0) and (255, 255, 255) in colours
    assert any(b > 200 and r < 60 for r, _, b in colours)  # the marker
    assert previewable(fig) and not previewable(go.Figure([go.Mesh3d(x=[0], y=[0], z=[0])]))
    assert not previewable(go.Figure())
    assert not previewable(go.Figure([go.Scatter3d(x=[0, 1], y=[0, 1], z=[0, 1], mode="lines")]))


# ---- what each number on the pages is -----------------------------------------------------------
def _decoded(value) -> np.ndarray:
    """A spec array as numbers: a JSON list, or plotly's typed array {dtype, bdata[, shape]}."""
    if isinstance(value, dict):
        flat = np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
        shape = value.get("shape")
        if shape is not None:
            shape = [int(v) for v in str(shape).split(",")] if isinstance(shape, str) else shape
            flat = flat.reshape(shape)
        return flat.astype(float)
    return np.asarray(value, dtype=float)


def _table_rows(html: str, fid: str) -> list[list[str]]:
    """The body rows (cell texts) of the page's table whose data file is ``data/<fid>.csv``."""
    tables = re.findall(
        r"<table>((?:(?!<table>).)*?)</table>\s*<p class=\"downloads\">Data: "
        rf'<a href="data/{re.escape(fid)}\.csv"',
        html,
        flags=re.S,
    )
    assert len(tables) == 1, fid
    body = re.search(r"<tbody>(.*?)</tbody>", tables[0], flags=re.S).group(1)
    return [
        [unescape(c) for c in re.findall(r"<td>(.*?)</td>", row)]
        for row in re.findall(r"<tr>(.*?)</tr>", body, flags=re.S)
    ]


def _dataset(site, name: str) -> Path:
    return next(d for d in site["datasets"] if d.name.startswith(f"{name}-"))


def test_wcap_error_bars_are_2_se_and_the_convergence_band_1_96_se(site):
    """|W∩|(δ): each definition's points are the wcap table's values with error bars of 2 SE (the
    caption's ±2 SE), |W1| its line; |W1| against N: the estimate and a band of ±1.96 SE, all read
    from the parquet files."""
    for study in ("planar2", "puma"):
        directory = _dataset(site, study)
        wcap = pd.read_parquet(directory / "wcap.parquet")
        conv = pd.read_parquet(directory / "convergence.parquet")
        html = (site["out"] / f"{study}-measures.html").read_text(encoding="utf-8")
        spec = _spec(html, f"{study}-wcap")
        names = {
            "|W∩| (multiplicity-weighted)": "wcap",
            "|W∩| as an area/volume": "wcap_area",
            "|W∩| with min(m1, m2)": "wcap_min",
        }
        traces = {tr["name"]: tr for tr in spec["data"]}
        assert set(traces) == set(names)
        for name, col in names.items():
            tr = traces[name]
            np.testing.assert_allclose(_decoded(tr["x"]), wcap["delta"], rtol=1e-12)
            np.testing.assert_allclose(_decoded(tr["y"]), wcap[col], rtol=1e-12)
            bars = _decoded(tr["error_y"]["array"])
            np.testing.assert_allclose(bars, 2 * wcap[f"{col}_se"], rtol=1e-12)
            assert (bars > 0).any(), name
        (line,) = spec["layout"]["shapes"]
        assert line["y0"] == line["y1"] == pytest.approx(wcap["W1"].iloc[0], rel=1e-12)
        spec = _spec(html, f"{study}-convergence")
        band, estimate = spec["data"][:2]
        w, se = conv["W1"].to_numpy(), conv["W1_se"].to_numpy()
        np.testing.assert_allclose(_decoded(estimate["y"]), w, rtol=1e-12)
        np.testing.assert_allclose(_decoded(estimate["customdata"]), se, rtol=1e-12)
        np.testing.assert_allclose(
            _decoded(band["y"]), np.concatenate([w + 1.96 * se, (w - 1.96 * se)[::-1]]), rtol=1e-12
        )
        np.testing.assert_allclose(
            _decoded(band["x"]), np.concatenate([conv["n"], conv["n"][::-1]]), rtol=0
        )


def test_the_overview_states_each_optimum_with_its_se_and_ties(site):
    """The overview's headline table: per optimum row of the dataset, its δ*, a*, then Ω ± SE (the
    value first, to 4 digits; the SE to 2) and the number of cells tied."""
    html = (site["out"] / "index.html").read_text(encoding="utf-8")
    for study in ("planar2", "puma"):
        opt = pd.read_parquet(_dataset(site, study) / "optimum.parquet")
        rows = _table_rows(html, f"{study}-optimum")
        shown = {tuple(r) for r in rows}
        assert len(opt) > 0
        for _, r in opt.iterrows():
            lam = {0.0: "0", 1.0: "1"}.get(r["lam"], "1/3")
            want = (
                r["count"],
                r["segment"],
                lam,
                f"{r['yaw2']:g}",
                f"{r['delta']:.4g}",
                f"{r['a']:.4g}",
                f"{r['omega']:.4g} ± {r['omega_se']:.2g}",
                str(int(r["n_tied"])),
            )
            assert want in shown, (study, want)


def test_the_lambda_sliders_carry_the_stored_optimum_and_ties(site):
    """Each Ω map's slider payload holds, per stored λ, the dataset's optimum (δ*, a*, Ω, SE) and
    exactly the omega table's tied cells of that map, so the marks at a stored λ are the
    dataset's."""
    checked = 0
    for study in ("planar2", "arms"):
        omega = pd.read_parquet(_dataset(site, study) / "omega.parquet")
        html = (site["out"] / f"{study}-omega.html").read_text(encoding="utf-8")
        payloads = re.findall(
            r'<script type="application/json" class="omega-data" data-fig="([^"]+)">(.*?)</script>',
            html,
        )
        assert payloads
        for fid, text in payloads:
            count, seg, helper = re.fullmatch(
                rf"{study}-omega-(held|pairs)-seg(.+?)(?:-r2(.+))?", fid
            ).groups()
            cells = omega[(omega["count"] == count) & (omega["segment"] == seg)]
            if helper is not None:
                cells = cells[cells["robot2"] == helper]
            for stored in json.loads(text)["stored"]:
                at = cells[np.isclose(cells["lam"], stored["lam"], atol=1e-12)]
                tied = at[at["tied"]]
                assert 0 < len(tied) < len(at) or len(at) <= 2, (fid, stored["lam"])
                assert sorted(zip(stored["tied_delta"], stored["tied_a"])) == sorted(
                    zip(tied["delta"], tied["a"])
                ), (fid, stored["lam"])
                assert stored["n_tied"] == len(tied)
                (best,) = at[at["is_optimum"]].itertuples()
                assert stored["best"] == [best.delta, best.a, best.omega, best.omega_se]
                checked += 1
    assert checked >= 12


def test_the_helpers_table_says_which_helpers_tie_with_the_best(site):
    """The helpers page: per segment and λ the helpers in rank order, each with its optimum Ω ± SE
    and cell, "best" for rank 1 and then "yes"/"no" as the dataset's helper_tied says, and its
    pair count's optimum and rank beside it."""
    opt = pd.read_parquet(_dataset(site, "arms") / "optimum.parquet")
    html = (site["out"] / "arms-helpers.html").read_text(encoding="utf-8")
    seen = set()
    for seg in ("3", "tool"):
        rows = _table_rows(html, f"arms-helpers-seg{seg}")
        held = opt[(opt["count"] == "held") & (opt["segment"] == seg)]
        assert len(rows) == len(held) == 6
        for row in rows:
            lam = {"0": 0.0, "1/3": 1 / 3, "1": 1.0}[row[0]]
            at = held[np.isclose(held["lam"], lam) & (held["robot2"] == row[2])]
            (r,) = at.itertuples()
            (p,) = opt[
                (opt["count"] == "pairs")
                & (opt["segment"] == seg)
                & np.isclose(opt["lam"], lam)
                & (opt["robot2"] == row[2])
            ].itertuples()
            tied = "best" if r.helper_rank == 1 else ("yes" if r.helper_tied else "no")
            seen.add(tied)
            assert row == [
                row[0],
                str(r.helper_rank),
                r.robot2,
                f"{r.omega:.4g} ± {r.omega_se:.2g}",
                f"{r.delta:.4g}",
                f"{r.a:.4g}",
                f"{r.yaw2:g}",
                tied,
                f"{p.omega:.4g} ± {p.omega_se:.2g}",
                str(p.helper_rank),
            ]
        ranks = [int(row[1]) for row in rows]
        assert ranks == [1, 2] * 3
    assert seen == {"best", "yes", "no"}


def _rows_after(html: str, header: str) -> list[list[str]]:
    """The body rows of the page's table whose header row starts with ``header``."""
    start = html.index(header)
    body = re.search(r"<tbody>(.*?)</tbody>", html[start:], flags=re.S).group(1)
    return [
        [unescape(c) for c in re.findall(r"<td>(.*?)</td>", row)]
        for row in re.findall(r"<tr>(.*?)</tr>", body, flags=re.S)
    ]


def test_the_method_page_counts_each_kind_of_path_where_it_arises(site):
    """The method page's failed-path tables: per place, metadata.json's failed paths, singular
    endpoints and retried targets in their own columns; per map, the maps table's sums and the
    number of points with a failed path or a singular endpoint (the points the maps mark)."""
    places = ["robot1", "robot2_wcap", "robot2_wf", "maps_robot1", "maps_robot2"]
    seen = 0
    for study in ("planar2", "puma", "arms"):
        directory = _dataset(site, study)
        meta = json.loads((directory / "metadata.json").read_text())
        html = (site["out"] / f"{study}-method.html").read_text(encoding="utf-8")
        rows = _rows_after(html, "<th>table</th><th>where</th>")
        assert [r[0] for r in rows] == ["samples", "wcap", "wf", "maps", "maps", ""]
        for row, key in zip(rows, places):
            want = [meta["failed_paths"][key], meta["singular_paths"][key]]
            assert row[2:] == [str(v) for v in [*want, meta["targets_retried"][key]]], (study, key)
        assert rows[-1][2] == str(meta["paths"])
        maps = pd.read_parquet(directory / "maps.parquet")
        per_map = _table_rows(html, f"{study}-failed-maps")
        groups = maps.groupby(["kind", "cell", "plane"], sort=False)
        assert len(per_map) == groups.ngroups
        for row, ((kind, cell, plane), g) in zip(per_map, groups):
            assert row == [
                kind,
                str(cell),
                plane,
                str(g["failed_paths"].sum()),
                str(g["singular_paths"].sum()),
                str((g["failed_paths"] > 0).sum()),
                str((g["singular_paths"] > 0).sum()),
            ], (study, kind, cell, plane)
            seen += int(row[4]) > 0
        wf = pd.read_parquet(directory / "wf.parquet")
        per_case = _table_rows(html, f"{study}-failed-paths")
        cases = wf.groupby(["robot2", "segment"], sort=False)
        assert [r[:2] for r in per_case] == [list(k) for k, _ in cases]
        for row, (_, g) in zip(per_case, cases):
            assert row[2:] == [str(g["failed_paths"].sum()), str(g["singular_paths"].sum())]
    assert seen > 0  # the planar origin's singular endpoints


def test_a_map_marks_real_but_outside_limits_only_where_no_configuration_is_in_limits(site):
    """The magenta category of a W1 map: exactly the points of the maps table with m1 = 0 and
    out1 > 0; a point with an in-limit configuration keeps its count's colour even when other
    solutions lie outside the limits."""
    maps = pd.read_parquet(_dataset(site, "planar2") / "maps.parquet")
    w1 = maps[maps["kind"] == "W1"]
    html = (site["out"] / "planar2-maps.html").read_text(encoding="utf-8")
    (fid,) = [f for f in re.findall(r'data-fig="(planar2-map-w1-[^"]+)"', html)]
    spec = _spec(html, fid)
    heat = {tr["name"]: tr for tr in spec["data"] if tr["type"] == "heatmap"}
    outside, counts = heat["real, outside limits"], heat["m1"]
    marked = ~np.isnan(_decoded(outside["z"]))
    shown = _decoded(counts["z"])
    grid = np.zeros(marked.shape, bool)
    want = (w1["m1"] == 0) & (w1["out1"] > 0)
    grid[w1["j"][want], w1["i"][want]] = True
    assert want.sum() > 0 and ((w1["m1"] > 0) & (w1["out1"] > 0)).sum() > 0
    np.testing.assert_array_equal(marked, grid)
    both = (w1["m1"] > 0) & (w1["out1"] > 0) & (w1["failed_paths"] == 0)
    both &= w1["singular_paths"] == 0
    np.testing.assert_array_equal(shown[w1["j"][both], w1["i"][both]], w1["m1"][both])


@pytest.mark.parametrize(
    "costs, says",
    [
        (None, None),
        (
            [16.98, 25.18, None, 18.1],
            "kept, as p*, the point whose paths to 100 real probe {kind} took",
        ),
        ([25.56, 38.0, 21.17], "21.2, where the first took 25.6"),
    ],
)
@pytest.mark.parametrize("params", [["x", "y"], ["x", "qw"]])
@pytest.mark.parametrize("grown_from", ["witness", "sampled"])
def test_the_method_page_says_how_p_star_was_chosen(costs, says, params, grown_from):
    """The system's prose names the start's choice among points p* (``start._best_start``), for a
    start grown from a witness (pose arms) or from a sampled configuration (position arms), and,
    for a quaternion, the sign it is tracked with; nothing of either where there is none. The
    start statistics' table keeps its numbers, not the costs' list."""
    from coopws.report.site import template_environment
    from coopws.report.system_items import system_items

    class Tables:
        def table(self, headers, rows, **_):
            return headers, rows

    stats = {grown_from: 1, "monodromy_loops": 6, "seconds": 1.2}
    if grown_from == "sampled":
        stats["root_bound"] = 8
    if costs is not None:
        stats["start_candidate_costs"] = costs
    system = {
        "name": "pose:arm", "unknowns": ["c1"], "params": params, "equations": ["c1"],
        "degrees": [2], "total_degree": 2, "start_solutions": 8, "start_stats": stats,
    }  # fmt: skip
    prose, (headers, rows) = system_items(Tables(), "s", system)
    extra = [["root bound"], ["8"]] if grown_from == "sampled" else [[], []]
    assert headers == ["system", grown_from, "monodromy loops", "seconds", *extra[0]]
    assert rows == [["pose:arm", "1", "6", "1.2", *extra[1]]]
    text = " ".join(
        template_environment().get_template("prose/system.html").render(item=prose).split()
    )
    assert ("nearer p*'s (q and −q" in text) == ("qw" in params)
    if says is None:
        assert "probe" not in text and "more random points" not in text
        return
    kind = (
        "poses (the tool frames of random joint angles)"
        if "qw" in params
        else "points (uniform in the arm's box, its studies' default sampling box)"
    )
    assert says.format(kind=kind) in text
    assert ("grew 8 start solutions from 1 witness" in text) == (grown_from == "witness")
    assert ("moved 1 configuration at random complex angles" in text) == (grown_from == "sampled")
    assert f"moved them to {len(costs) - 1} more random points" in text
    assert ("(1 not reached by every path)" in text) == (None in costs)
    assert ("the first, 17" in text) == (costs[0] == 16.98)
