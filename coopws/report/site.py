"""The offline static report: ``coopws site --datasets DIR... --out public``.

A page is a list of sections; a section holds typed items (prose, figures, tables) that the jinja2
templates in ``site_templates/`` render with autoescape: prose lives in ``site_templates/prose/``,
page content in :mod:`coopws.report.pages`, figures in :mod:`coopws.report.figures`. The output is a
pure function of the datasets and the recorded package versions: stable figure ids, no timestamps,
plotly.js shipped once under ``assets/``, only relative links, every figure's data beside it as CSV
and parquet.
"""

from __future__ import annotations

import importlib.resources
import json
import shutil
from importlib import metadata as importlib_metadata
from pathlib import Path

import pandas as pd
from markupsafe import Markup, escape

from .. import __version__
from ..errors import InputError
from ..study.dataset import Dataset, load_dataset
from . import pages as site_pages
from .collision_pages import collisions_page, has_collisions
from .pose_study_pages import PoseStudy, is_pose_study, load_pose_study, nav_links, pose_pages
from .preview import preview_png, previewable
from .reach_pages import ReachMap, is_reach_map, load_reach_map, reach_page
from .records import Figure, Link, Table, slug

# top-level site_templates/ in the repository, installed as the package coopws.site_templates
TEMPLATES = Path(str(importlib.resources.files("coopws.site_templates")))
ASSETS = ("style.css", "plots.js", "lambda.js")
MARKER = ".coopws-site"
# plotly.js's 2D partial bundle, of the same version as the python package's full one
# (npm plotly.js-cartesian-dist-min; tests/test_site.py checks the version), and what it draws
CARTESIAN = "plotly-cartesian.min.js"
CARTESIAN_TRACES = {
    "bar",
    "box",
    "contour",
    "heatmap",
    "histogram",
    "histogram2d",
    "histogram2dcontour",
    "image",
    "pie",
    "scatter",
    "scatterternary",
    "violin",
}
PLOT_CONFIG = {
    "displaylogo": False,
    "responsive": True,
    "modeBarButtonsToRemove": ["sendDataToCloud"],
}
PREVIEW_WIDTH = 700  # px of a 3D figure's static preview (about a grid column at 1400 px)
# a page above this many bytes of HTML says so at its top, with its figure count
PAGE_LIMIT = 3_000_000


def plot_html(fid: str, fig, height: int, preview: str | None = None) -> Markup:
    """The figure's empty div and its spec (data, layout, config) as JSON beside it: assets/plots.js
    draws it when it is scrolled near, so a page with many plots opens at the cost of its first
    screen. numpy arrays in ``fig`` are stored as plotly's base64 typed arrays, not number lists.
    With ``preview`` (a PNG's relative path) the div shows that picture and the figure is drawn
    when the picture is clicked (a 3D scene: seconds of software WebGL each)."""
    spec = json.loads(fig.to_json())  # plotly's encoder: numpy arrays become {dtype, bdata, shape}
    spec["config"] = PLOT_CONFIG
    text = json.dumps(spec, separators=(",", ":"), ensure_ascii=False).replace("</", "<\\/")
    title = escape(fig.layout.title.text or fid)
    inner = (
        f'<button type="button" class="plot-preview" title="Draw the interactive 3D view">'
        f"<strong>{title}</strong>"
        f'<img src="{preview}" alt="Static preview of the 3D figure: {title}" loading="lazy">'
        "<span>Static preview (drawn at build time): click to draw the interactive 3D view"
        "</span></button>"
        if preview
        else ""
    )
    return Markup(
        f'<div id="{fid}" class="plotly-graph-div" data-plot{" data-preview" if preview else ""}'
        f' style="height:{height}px; width:100%;">{inner}</div>\n<script type="application/json"'
        f' class="plot-spec" data-fig="{fid}">{text}</script>'
    )


def bundle(page) -> str:
    """The plotly.js bundle ``page`` loads: the 2D one (a third of the full bundle's bytes and
    start-up time) when every figure drawn on scrolling is 2D; a 3D figure drawn on a click then
    loads the full bundle (assets/plots.js)."""
    types = {t for sec in page.sections for item in sec.items for t in getattr(item, "traces", ())}
    return CARTESIAN if types <= CARTESIAN_TRACES else "plotly.min.js"


def find_datasets(paths: list[Path]) -> list[Path]:
    """Finished datasets among ``paths`` (each a dataset directory or a directory of datasets)."""
    found = []
    for path in paths:
        path = Path(path)
        if not path.is_dir():
            raise InputError("--datasets", str(path), "no such directory")
        if (path / "metadata.json").is_file():
            found.append(path)
            continue
        inner = sorted(p for p in path.iterdir() if (p / "metadata.json").is_file())
        if not inner:
            raise InputError(
                "--datasets",
                str(path),
                "holds no finished coopws dataset (run `coopws precompute` or `coopws reach` "
                "first)",
            )
        found += inner
    return found


def _add_once(found: dict, key: str, item, path: Path, what: str) -> None:
    """``found[key] = item``; InputError when ``key`` is already there (two of the same)."""
    if key in found:
        raise InputError(
            "--datasets",
            str(path),
            f"a second {what} {key!r} (also {found[key].path}); "
            "pass the dataset directories to use",
        )
    found[key] = item


def load_inputs(paths: list[Path]) -> tuple[list[Dataset], list[ReachMap], list[PoseStudy]]:
    """The study datasets among ``paths`` by study name, the reachability maps (metadata kind
    "reach") by robot and the pose studies (kind "pose-failure") by name; InputError when two are
    of the same study or robot."""
    studies: dict[str, Dataset] = {}
    maps: dict[str, ReachMap] = {}
    poses: dict[str, PoseStudy] = {}
    for path in find_datasets(paths):
        if is_reach_map(path):
            rm = load_reach_map(path)
            _add_once(maps, rm.name, rm, path, "reachability map of")
        elif is_pose_study(path):
            ps = load_pose_study(path)
            _add_once(poses, ps.name, ps, path, "pose study")
        else:
            ds = load_dataset(path)
            _add_once(studies, ds.name, ds, path, "dataset of study")
    return (
        [studies[k] for k in sorted(studies)],
        [maps[k] for k in sorted(maps)],
        [poses[k] for k in sorted(poses)],
    )


def build_versions() -> dict[str, str]:
    """The packages that shape the site's bytes: two builds with these versions are identical."""
    from plotly.offline import get_plotlyjs_version

    return {
        "coopws": __version__,
        "plotly": importlib_metadata.version("plotly"),
        "plotly.js": get_plotlyjs_version(),
        "jinja2": importlib_metadata.version("jinja2"),
    }


def heavy_note(page, size: int) -> str:
    """Why a page is over PAGE_LIMIT: its figures' data (their count), drawn as they are scrolled
    to."""
    figures = sum(1 for sec in page.sections for item in sec.items if item.kind == "figure")
    return (
        f"This page is {size / 1e6:.1f} MB: the data of its {figures} figures (the study's map "
        "resolution sets it). Each figure is drawn when it is scrolled to."
    )


def template_environment():
    """The site's jinja2 environment: its templates, autoescaped, block tags' lines trimmed."""
    from jinja2 import Environment, FileSystemLoader, StrictUndefined

    return Environment(
        loader=FileSystemLoader(str(TEMPLATES)),
        autoescape=True,
        undefined=StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


class Builder:
    """Writes pages and their figures' data into ``out``; the content is from ``report.pages``."""

    def __init__(self, studies: list[Dataset], out: Path, maps: list[ReachMap] = (), poses=()):
        self.studies, self.maps, self.out = studies, list(maps), Path(out)
        self.poses = list(poses)  # the pose fault-tolerance studies
        self.env = template_environment()
        self.versions = build_versions()
        self.models = {}
        for s in studies:
            for name, model in s.models().items():
                self.models.setdefault(name, model)
        for ps in self.poses:
            for name, model in ps.models().items():
                self.models.setdefault(name, model)
        for rm in self.maps:
            self.models.setdefault(rm.name, rm.robot)

    # each figure: its div, plus its data written as CSV and parquet beside it
    def figure(
        self,
        fid: str,
        fig,
        data: pd.DataFrame,
        caption: str = "",
        height: int = 480,
        preview: bool = False,
    ) -> Figure:
        """A Figure of plotly ``fig`` as div ``fid`` (pages load plotly.js), its data written.
        ``preview``: a 3D figure is shown as a picture (data/``fid``.png) until it is clicked."""
        links = self.write_data(fid, data)
        png = None
        if preview and previewable(fig):
            png = f"data/{fid}.png"
            (self.out / png).write_bytes(preview_png(fig, PREVIEW_WIDTH, height - 40))
        traces = () if png else tuple(sorted({tr.type for tr in fig.data}))
        return Figure(fid, plot_html(fid, fig, height, png), caption, links, traces=traces)

    def write_data(self, fid: str, data: pd.DataFrame) -> list[Link]:
        """Write ``data`` to data/``fid``.csv and .parquet; the two download links."""
        folder = self.out / "data"
        folder.mkdir(parents=True, exist_ok=True)
        data = data.reset_index(drop=True)
        data.to_csv(folder / f"{fid}.csv", index=False, lineterminator="\n")
        data.to_parquet(folder / f"{fid}.parquet", index=False)
        return [Link(f"data/{fid}.csv", "CSV"), Link(f"data/{fid}.parquet", "parquet")]

    def table(
        self,
        header: list,
        rows: list,
        caption: str = "",
        fid: str | None = None,
        data: pd.DataFrame | None = None,
    ) -> Table:
        """A Table; its data written for download when ``fid`` and ``data`` are given."""
        downloads = self.write_data(fid, data) if fid is not None and data is not None else []
        return Table(header, rows, caption, downloads)

    def build(self) -> None:
        """Write the whole site: assets, data/site.json and every page."""
        (self.out / "assets").mkdir(parents=True, exist_ok=True)
        self.copy_assets()
        (self.out / "data").mkdir(exist_ok=True)
        (self.out / "data" / "site.json").write_text(
            json.dumps({"versions": self.versions}, indent=1, sort_keys=True) + "\n"
        )
        robots = list(self.models)
        pages = [site_pages.index_page(self, robots)] + [
            site_pages.robot_page(self, name) for name in robots
        ]
        for s in self.studies:
            if s.compares_helpers:
                pages.append(site_pages.helpers_page(self, s))
            pages += [
                site_pages.maps_page(self, s),
                site_pages.omega_page(self, s),
                site_pages.measures_page(self, s),
                site_pages.method_page(self, s),
            ]
            if has_collisions(s):
                pages.append(collisions_page(self, s))
        pages += [page for ps in self.poses for page in pose_pages(self, ps)]
        pages += [reach_page(self, rm) for rm in self.maps]
        nav = self.nav(robots)
        for page in pages:
            page.plotly = bundle(page)
            html = self.env.get_template("page.html").render(page=page, nav=nav)
            if len(html.encode()) > PAGE_LIMIT:  # heavy: the page says so, and why
                page.note = heavy_note(page, len(html.encode()))
                html = self.env.get_template("page.html").render(page=page, nav=nav)
            (self.out / page.file).write_text(html, encoding="utf-8")

    def copy_assets(self) -> None:
        """Copy plotly.min.js and the templates' static assets into out/assets."""
        import plotly

        shutil.copyfile(
            Path(plotly.__file__).parent / "package_data" / "plotly.min.js",
            self.out / "assets" / "plotly.min.js",
        )
        for name in (*ASSETS, CARTESIAN):
            shutil.copyfile(TEMPLATES / name, self.out / "assets" / name)

    def nav(self, robots) -> list[Link]:
        """The navigation links: overview, robots, each study's pages, the reachability maps."""
        items = [Link("index.html", "Overview")] + [
            Link(f"robot-{slug(r)}.html", f"Robot {r}") for r in robots
        ]
        for s in self.studies:
            if s.compares_helpers:
                items.append(Link(f"{s.name}-helpers.html", f"{s.name}: helpers compared"))
            items += [
                Link(f"{s.name}-maps.html", f"{s.name}: maps"),
                Link(f"{s.name}-omega.html", f"{s.name}: Ω_λ"),
                Link(f"{s.name}-measures.html", f"{s.name}: measures"),
                Link(f"{s.name}-method.html", f"{s.name}: method"),
            ]
            if has_collisions(s):
                items.append(Link(f"{s.name}-collisions.html", f"{s.name}: collisions"))
        items += [link for ps in self.poses for link in nav_links(ps)]
        items += [Link(rm.file, f"{rm.name}: reachability") for rm in self.maps]
        return items


def build_site(datasets: list[Path], out: Path) -> Path:
    """Render the site into a fresh directory beside ``out``, then swap it in (never half-written).

    An existing ``out`` is replaced only when it is empty or an earlier coopws site.
    """
    studies, maps, poses = load_inputs(datasets)
    out = Path(out)
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / MARKER).exists())):
        raise InputError(
            "--out", str(out), "exists and is not a coopws site; refusing to replace it"
        )
    staging = out.with_name(f".{out.name}.building")
    try:
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
    except OSError as exc:
        raise InputError("--out", str(out), f"not writable ({exc.strerror})") from None
    try:
        Builder(studies, staging, maps, poses).build()
        (staging / MARKER).write_text("built by coopws site\n")
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    staging.rename(out)
    return out
