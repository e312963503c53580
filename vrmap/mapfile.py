"""Graph map files: `vrmap-map/1` JSON (atomic save, validated load) and GeoJSON export."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from vrmap.cell import Cell
from vrmap.graphmap import GraphMap
from vrmap.params import Params

FORMAT = "vrmap-map/1"


class MapFileError(ValueError):
    """A map file that cannot be used; the message is one line: file, field, problem."""


def to_dict(gmap: GraphMap) -> dict:
    nodes = []
    for i in range(gmap.n):
        node = {"id": i, "x": float(gmap.xy[i, 0]), "y": float(gmap.xy[i, 1]),
                "visited": bool(gmap.visited[i])}
        if gmap.visited[i]:
            node["cell"] = {"R": float(gmap.radius[i]), "f": gmap.f[i].tolist()}
        nodes.append(node)
    links = [[a, b] for a in range(gmap.n) for b in sorted(gmap.adj[a]) if a < b]
    return {"format": FORMAT, "params": gmap.params.to_dict(), "nodes": nodes, "links": links}


def write_json_atomic(path: str | Path, data: dict) -> None:
    """Write JSON so that `path` holds either its old content or all of the new one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes it private; give it the usual mode
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, separators=(",", ":"))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def save(gmap: GraphMap, path: str | Path) -> None:
    write_json_atomic(path, to_dict(gmap))


def load(path: str | Path) -> GraphMap:
    """Read and validate a map file; raises MapFileError naming the file, field and problem."""
    name = str(path)
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise MapFileError(f"{name}: cannot read: {e.strerror or e}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise MapFileError(f"{name}: not JSON: {e.msg} at line {e.lineno} column {e.colno}") \
            from None
    try:
        return from_dict(data)
    except MapFileError as e:
        raise MapFileError(f"{name}: {e}") from None


def from_dict(data) -> GraphMap:
    """Build a GraphMap from parsed JSON; MapFileError("field: problem") if it is not valid."""
    if not isinstance(data, dict):
        raise MapFileError("top level: expected an object")
    if data.get("format") != FORMAT:
        raise MapFileError(f"format: expected {FORMAT!r}, got {data.get('format')!r}")
    params = _params(data.get("params"))
    nodes, links = data.get("nodes"), data.get("links")
    if not isinstance(nodes, list):
        raise MapFileError("nodes: expected a list")
    if not isinstance(links, list):
        raise MapFileError("links: expected a list")
    gmap = GraphMap(params)
    for i, node in enumerate(nodes):
        x, y, cell = _node(node, i, params)
        nid = gmap.add_node(x, y)
        if cell is not None:
            gmap.set_cell(nid, Cell(gmap.xy[nid], *cell))
    for k, link in enumerate(links):
        if not (isinstance(link, list) and len(link) == 2
                and all(_is_int(v) and 0 <= v < gmap.n for v in link) and link[0] != link[1]):
            raise MapFileError(f"links[{k}]: expected [a, b] with two different node ids "
                               f"below {gmap.n}, got {link!r}")
        gmap.link(*link)
    return gmap


def _params(raw) -> Params:
    if not isinstance(raw, dict):
        raise MapFileError("params: expected an object")
    known = set(Params.__dataclass_fields__)
    unknown = sorted(set(raw) - known)
    if unknown:
        raise MapFileError(f"params.{unknown[0]}: unknown parameter")
    try:
        return Params(**raw)
    except (TypeError, ValueError) as e:
        raise MapFileError(f"params.{e}") from None


def _node(node, i: int, params: Params):
    where = f"nodes[{i}]"
    if not isinstance(node, dict):
        raise MapFileError(f"{where}: expected an object")
    if node.get("id") != i or not _is_int(node.get("id")):
        raise MapFileError(f"{where}.id: expected {i} (ids are 0, 1, 2, ... in order)")
    for key in ("x", "y"):
        if not _is_finite(node.get(key)):
            raise MapFileError(f"{where}.{key}: expected a finite number, got {node.get(key)!r}")
    visited = node.get("visited")
    if not isinstance(visited, bool):
        raise MapFileError(f"{where}.visited: expected true or false")
    cell = node.get("cell")
    if not visited:
        if cell is not None:
            raise MapFileError(f"{where}.cell: an unvisited node has no cell")
        return node["x"], node["y"], None
    if not isinstance(cell, dict):
        raise MapFileError(f"{where}.cell: a visited node needs a cell")
    radius, f = cell.get("R"), cell.get("f")
    if not _is_finite(radius) or radius <= 0:
        raise MapFileError(f"{where}.cell.R: expected a positive number, got {radius!r}")
    if not isinstance(f, list) or len(f) != params.m:
        raise MapFileError(f"{where}.cell.f: expected a list of m = {params.m} numbers")
    if not all(_is_finite(v) for v in f):
        raise MapFileError(f"{where}.cell.f: every value must be a finite number")
    f = np.asarray(f, float)
    if f.min() < 0 or f.max() > radius * (1 + 1e-9):
        raise MapFileError(f"{where}.cell.f: values must lie in [0, R = {radius}]")
    return node["x"], node["y"], (radius, f)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def to_geojson(gmap: GraphMap) -> dict:
    """Cells as Polygons, nodes as Points, links as LineStrings (map frame, metres)."""
    features = []
    for i in range(gmap.n):
        cell = gmap.cell(i)
        if cell is not None:
            ring = cell.vertices().tolist()
            features.append(_feature("Polygon", [ring + ring[:1]],
                                     {"kind": "cell", "node": i, "R": cell.radius}))
    for i in range(gmap.n):
        features.append(_feature("Point", gmap.xy[i].tolist(),
                                 {"kind": "node", "id": i, "visited": bool(gmap.visited[i])}))
    for a in range(gmap.n):
        for b, cost in sorted(gmap.adj[a].items()):
            if a < b:
                features.append(_feature("LineString", [gmap.xy[a].tolist(), gmap.xy[b].tolist()],
                                         {"kind": "link", "a": a, "b": b, "length_m": cost}))
    return {"type": "FeatureCollection", "features": features}


def _feature(kind: str, coords, props: dict) -> dict:
    return {"type": "Feature", "geometry": {"type": kind, "coordinates": coords},
            "properties": props}


def export_geojson(gmap: GraphMap, path: str | Path) -> None:
    write_json_atomic(path, to_geojson(gmap))
