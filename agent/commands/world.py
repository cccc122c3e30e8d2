"""`agent world show`: pictures of a generated apartment (map and head camera)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from PIL import Image

from agent.commands.common import add_world_args, make_world, write_atomically


def register(sub: argparse._SubParsersAction) -> None:
    world = sub.add_parser("world", help="inspect the simulated apartment")
    world_sub = world.add_subparsers(dest="world_command", metavar="SUBCOMMAND", required=True)
    show = world_sub.add_parser(
        "show", help="write PNGs: labelled top-down map, head camera RGB, depth, segmentation",
        description="Build the apartment for a seed and split and write pictures of it to --out.")
    add_world_args(show)
    show.add_argument("--out", type=Path, default=Path("out/world"), help="output folder (default: out/world)")
    show.set_defaults(handler=show_world)


def show_world(args: argparse.Namespace) -> int:
    from worlds.visualize import colorize_depth, label_segmentation, top_down_map, upright

    world = make_world(args.seed, args.split)
    with world:
        obs = world.observe()
        pictures = {
            "map.png": top_down_map(world),
            "head_rgb.png": Image.fromarray(upright(obs.head.rgb)),
            "head_depth.png": Image.fromarray(upright(colorize_depth(obs.head.depth))),
            "head_segmentation.png": label_segmentation(world, upright(obs.head.segmentation)),
        }
        if obs.gripper is not None:
            pictures["gripper_rgb.png"] = Image.fromarray(obs.gripper.rgb)
        summary = {
            "seed": args.seed, "split": args.split,
            "rooms": [r.name for r in world.apartment.layout.rooms],
            "furniture": {f.name: {"category": f.category, "room": f.room,
                                   "pose": [round(f.pose.x, 3), round(f.pose.y, 3), round(f.pose.yaw, 3)]}
                          for f in world.apartment.furniture},
            "objects": {o.name: {"category": o.category, "role": o.role} for o in world.apartment.objects
                        if o.role != "candy"},
            "robot_start": list(world.joint_state().base),
        }

    def write(folder: Path) -> None:
        for name, picture in pictures.items():
            picture.save(folder / name)
        (folder / "world.json").write_text(json.dumps(summary, indent=2))

    write_atomically(args.out, write)
    print(f"seed {args.seed} ({args.split}): rooms {', '.join(summary['rooms'])}; "
          f"{len(summary['furniture'])} furniture, {len(summary['objects'])} objects")
    for name in pictures:
        print(f"  wrote {args.out / name}")
    return 0
