"""The site's heaviest page in headless Chromium: milliseconds from navigation until its first
screen is drawn and until every plot is drawn, scrolling to each plot in turn as a reader would
(plots are drawn when scrolled to; a 3D figure shows its static preview until clicked) with the
CPU seconds the browser's processes spent (whatever else loads the machine), then what each 3D
scene costs when its preview is clicked. `python -m benchmarks.pages [SITE]` times SITE's
heaviest page; without SITE it builds a site of the map-heavy study below first. `make bench`
prints the same figures."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

# the real-arm study at the paper's map resolution (61 x 61 on three slices, a map cell for each
# helper: the ur5 maps page, the heaviest), with few samples: the page's weight is the maps'
HEAVY_STUDY = """
name = "ur5"
robot1 = "ur5"
robot2 = ["ur5", "ur10"]
samples = 200
seed = 1
delta = { start = 0.0, stop = 2.0, num = 16 }
a = { start = 0.01, stop = 1.0, num = 16 }
segments = ["1", "2", "3", "tool"]
lam = [0.0, "1/3", 1.0]
[maps]
resolution = 61
slices = ["x=0", "y=0", "z=0"]
[[maps.cells]]
delta = 0.8
a = 0.5
segment = "3"
"""
DRAWN = """d => !!(d.querySelector('.main-svg') && (d.querySelector(
    '.plot .trace, .plot path, .heatmaplayer image, .contourlayer path')
    || d.querySelector('canvas')))"""
# a figure that waits for a click is shown when its preview picture is loaded
SHOWN = f"""d => d.hasAttribute('data-preview') && !d.hasAttribute('data-drawn')
    ? (i => !!i && i.complete && i.naturalWidth > 0)(d.querySelector('.plot-preview img'))
    : ({DRAWN})(d)"""


def heaviest(site: Path) -> Path:
    """The largest HTML page of a built site."""
    return max(Path(site).glob("*.html"), key=lambda p: p.stat().st_size)


def _cpu_s(profile: str) -> float:
    """CPU seconds (user + system) so far of the Chromium started with ``profile`` and of its
    child processes (renderer, GPU: software WebGL runs there): what the page cost, whatever the
    machine's load."""
    tick = os.sysconf("SC_CLK_TCK")
    flag = f"--user-data-dir={profile}".encode()
    parent, cpu, roots = {}, {}, []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:  # the process ended meanwhile
            continue
        pid, fields = int(stat.parent.name), text[text.rindex(")") + 2 :].split()
        parent[pid] = int(fields[1])
        cpu[pid] = (int(fields[11]) + int(fields[12])) / tick
        if flag in cmdline:
            roots.append(pid)
    total, todo = 0.0, [pid for pid in roots if parent[pid] not in roots]
    while todo:
        pid = todo.pop()
        total += cpu[pid]
        todo += [child for child, pp in parent.items() if pp == pid]
    return total


def render_ms(page_path: Path) -> dict:  # size: one browser session, its timings in order
    """Open ``page_path`` at 1400 x 1000 and scroll to each plot until it is drawn: ms since
    navigation when the load event ended with the first screen drawn, and when all plots were
    (a 3D figure's preview shown), with the CPU seconds the browser spent until then; then ms
    per 3D scene drawn by a click on its preview."""
    from playwright.sync_api import sync_playwright

    from tests.support import CHROMIUM_ARGS

    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            profile,
            executable_path=chromium,
            args=CHROMIUM_ARGS,
            viewport={"width": 1400, "height": 1000},
        )
        page = context.new_page()
        load = os.getloadavg()[0]  # other processes on the machine: the wall times scale with it
        cpu0 = _cpu_s(profile)
        page.goto(Path(page_path).resolve().as_uri(), wait_until="load")
        loaded = page.evaluate("() => performance.now()")
        ids = page.evaluate(
            "() => Array.from(document.querySelectorAll('.plotly-graph-div')).map(d => d.id)"
        )
        for fid in ids:
            page.eval_on_selector(f"#{fid}", "d => d.scrollIntoView({block: 'center'})")
            page.wait_for_function(f"() => ({SHOWN})(document.getElementById('{fid}'))", timeout=0)
        drawn = page.evaluate("() => performance.now()")
        cpu = _cpu_s(profile) - cpu0
        scenes = _click_scenes(page)
        context.close()
    return {
        "page": Path(page_path).name,
        "html_mb": Path(page_path).stat().st_size / 1e6,
        "plots": len(ids),
        "machine_load_1min": load,
        "load_ms": loaded,
        "all_plots_drawn_ms": drawn,
        "all_plots_cpu_s": cpu,
        "previews": len(scenes),
        "scene_on_click_max_ms": max(scenes, default=0.0),
        "scenes_on_click_total_ms": sum(scenes),
    }


def _click_scenes(page) -> list[float]:
    """Click each 3D figure's preview in turn: ms until its scene is drawn, per figure."""
    ids = page.evaluate(
        "() => Array.from(document.querySelectorAll('.plotly-graph-div[data-preview]'))"
        ".map(d => d.id)"
    )
    times = []
    for fid in ids:
        page.eval_on_selector(f"#{fid}", "d => d.scrollIntoView({block: 'center'})")
        start = page.evaluate("() => performance.now()")
        page.click(f"#{fid} .plot-preview")
        page.wait_for_function(f"() => ({DRAWN})(document.getElementById('{fid}'))", timeout=0)
        times.append(page.evaluate("() => performance.now()") - start)
    return times


def build_heavy_site(root: Path) -> Path:
    """A site of HEAVY_STUDY under ``root`` (precomputed there)."""
    from coopws.report.site import build_site
    from coopws.study.config import load_study
    from coopws.study.run import precompute

    config = Path(root) / "ur5.toml"
    config.write_text(HEAVY_STUDY)
    dataset = precompute(load_study(config), Path(root) / "datasets", quiet=True)
    return build_site([dataset], Path(root) / "public")


def page_figures() -> dict:
    """The render figures of the heavy study's heaviest page, built afresh."""
    with tempfile.TemporaryDirectory() as tmp:
        return render_ms(heaviest(build_heavy_site(Path(tmp))))


def main(argv: list[str]) -> None:
    """Print the figures for SITE's heaviest page (or the heavy study's)."""
    figures = render_ms(heaviest(Path(argv[0]))) if argv else page_figures()
    for key, value in figures.items():
        print(
            f"page_render_{key}: {value:.4g}"
            if isinstance(value, float)
            else f"page_render_{key}: {value}"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
