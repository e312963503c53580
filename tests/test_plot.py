"""The paper-style figure is a real PNG with the map drawn on it."""

import numpy as np
from PIL import Image

from vrmap.graphmap import GraphMap
from vrmap.navigator import Navigator
from vrmap.params import Params
from vrmap.planar import PlanarBase
from vrmap.plot import save_map_figure


def test_figure_shows_cells_nodes_and_path(lab, tmp_path):
    obstacles, bounds, start, goal, _ = lab
    gmap = GraphMap(Params())
    result = Navigator(PlanarBase(obstacles, bounds, start), gmap).run(goal)
    out = tmp_path / "run.png"
    save_map_figure(out, gmap, obstacles=obstacles, bounds=bounds, path=result.waypoints,
                    start=start, goal=goal, title="lab")
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert img.shape[0] > 200 and img.shape[1] > 400
    red = (img[..., 0] > 180) & (img[..., 1] < 60) & (img[..., 2] < 90)  # the crimson path
    light_blue = (img[..., 2] > 200) & (img[..., 0] < 230) & (img[..., 0] > 150)  # cells
    assert red.sum() > 200 and light_blue.sum() > 1000
