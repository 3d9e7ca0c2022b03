"""The site's content records: a page holds sections, a section typed items (prose, figures,
tables), which the jinja2 templates render with autoescape."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from markupsafe import Markup


@dataclass(frozen=True)
class Link:
    """A hyperlink: ``href`` relative to the site root, and its text."""

    href: str
    text: str


@dataclass(frozen=True)
class Prose:
    """A prose block: ``site_templates/prose/<template>`` rendered with ``context`` (as ``p``)."""

    template: str
    context: dict = field(default_factory=dict)
    kind: str = "prose"


@dataclass(frozen=True)
class Figure:
    """A plotly figure's HTML (``id`` its div), caption and downloads; Ω maps carry ``omega``."""

    id: str
    html: Markup
    caption: str
    downloads: list
    omega: str | None = None  # the λ slider's data (JSON), for Ω maps
    lam0: float = 0.0
    kind: str = "figure"
    traces: tuple = ()  # the trace types drawn as the page is scrolled (not a preview's)


@dataclass(frozen=True)
class Table:
    """A table: header, rows of cells (text or Link), caption and data downloads."""

    header: list
    rows: list  # cells: text or Link
    caption: str
    downloads: list
    kind: str = "table"


@dataclass
class Section:
    """A titled part of a page: figures, tables and prose; ``grid`` lays them side by side."""

    title: str | None
    items: list
    grid: bool = False

    @property
    def anchor(self) -> str | None:
        """The title's slug, the section's id in the page (None when untitled)."""
        return slug(self.title) if self.title else None


@dataclass
class Page:
    """One HTML page of the site: its file name, title and sections."""

    file: str
    title: str
    sections: list[Section] = field(default_factory=list)
    note: str = ""  # shown under the title: why the page is heavy, when it is
    plotly: str = "plotly.min.js"  # the bundle it loads (site.bundle: the 2D one where it does)


def slug(text: str) -> str:
    """``text`` lower-cased, runs of other characters than a-z and 0-9 made one "-"."""
    return re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-")
