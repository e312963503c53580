"""Paper-style figures of a graph map: cells light, nodes as dots, links, the driven path."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402

from vrmap.graphmap import GraphMap  # noqa: E402


def draw_map(ax, gmap: GraphMap, obstacles=(), bounds=None, path=None, start=None, goal=None,
             title: str | None = None) -> None:
    """Draw onto a matplotlib Axes; `obstacles` are shapely polygons, `path` (k, 2) points."""
    if bounds is not None:
        x0, y0, x1, y1 = bounds
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.2", lw=1.5)
    for poly in obstacles:
        for part in getattr(poly, "geoms", [poly]):
            if isinstance(part, shapely.Polygon):
                ax.fill(*part.exterior.xy, color="0.35", zorder=1)
    visited = np.flatnonzero(gmap.visited[: gmap.n])
    cells = [gmap.cell(int(i)).vertices() for i in visited]
    if cells:
        ax.add_collection(PolyCollection(cells, facecolor=(0.55, 0.75, 0.95, 0.25),
                                         edgecolor=(0.35, 0.55, 0.85, 0.5), lw=0.4, zorder=2))
    segs = [(gmap.xy[a], gmap.xy[b]) for a in range(gmap.n) for b in gmap.adj[a] if a < b]
    if segs:
        ax.add_collection(LineCollection(segs, colors="0.45", lw=0.5, zorder=3))
    xy = gmap.xy[: gmap.n]
    seen = gmap.visited[: gmap.n]
    ax.scatter(xy[seen, 0], xy[seen, 1], s=10, c="k", zorder=4, label="visited node")
    ax.scatter(xy[~seen, 0], xy[~seen, 1], s=12, facecolors="white", edgecolors="k", lw=0.7,
               zorder=4, label="unvisited node")
    if path is not None and len(path) > 1:
        p = np.asarray(path)
        ax.plot(p[:, 0], p[:, 1], color="crimson", lw=1.4, zorder=5, label="path")
    if start is not None:
        ax.plot(*start, marker="s", color="green", ms=8, zorder=6, label="start")
    if goal is not None:
        ax.plot(*goal, marker="*", color="orange", mec="k", ms=13, zorder=6, label="goal")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)


def save_map_figure(out: str | Path, gmap: GraphMap, **kwargs) -> None:
    """Draw the map (see `draw_map`) into a PNG at `out`."""
    bounds = kwargs.get("bounds")
    if bounds is not None:
        w, h = bounds[2] - bounds[0], bounds[3] - bounds[1]
        width = min(14.0, max(6.0, 1.6 * w))
        size = (width, min(14.0, max(3.5, width * h / w + 1.0)))  # keep the map's aspect
    else:
        size = (8, 6)
    fig, ax = plt.subplots(figsize=size, dpi=110)
    try:
        draw_map(ax, gmap, **kwargs)
        fig.tight_layout()
        fig.savefig(out, format="png")
    finally:
        plt.close(fig)
