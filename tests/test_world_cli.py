"""`agent world show` writes real pictures of the apartment."""

import json

import numpy as np
from PIL import Image

from agent.cli import main


def test_world_show_writes_map_and_head_images(tmp_path, capsys):
    out = tmp_path / "world"
    assert main(["world", "show", "--seed", "2", "--split", "unseen", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"map.png", "head_rgb.png", "head_depth.png", "head_segmentation.png", "world.json"} <= names
    head = np.asarray(Image.open(out / "head_rgb.png"))
    assert head.shape == (424, 240, 3), "shown upright: the sensor is mounted sideways"
    assert head.std() > 10, "a real render, not a blank image"
    depth = np.asarray(Image.open(out / "head_depth.png"))
    assert len(np.unique(depth.reshape(-1, 3), axis=0)) > 20
    world = json.loads((out / "world.json").read_text())
    assert world["split"] == "unseen" and set(world["rooms"]) == {"kitchen", "living room", "bedroom"}
    map_img = np.asarray(Image.open(out / "map.png"))
    assert map_img.shape[1] > map_img.shape[0] > 200
    assert "wrote" in capsys.readouterr().out
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "no temporary folder left behind"
