"""``agent demos collect`` and ``agent demos show``: keyframe demonstrations by the scripted experts.

    agent demos collect --skill open_fridge --episodes 12 --split seen --out data/demos
    agent demos show data/demos/open_fridge.h5 --episode open_fridge/seed_00003 --out out/demo.png

``collect`` runs episodes for seeds S, S+1, ... (one `collect_episode` each) and appends each
successful demonstration to ``<out>/<skill>.h5`` (`DemoFile`, one group per episode) and every
attempt's result to ``<out>/<skill>.attempts.jsonl``; a rerun skips seeds already attempted, so
an interrupted collection resumes where it stopped. ``show`` draws an episode's cloud (top-down
and oblique), its target mask, interaction point and keyframes to a PNG.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from agent.commands.common import (
    SPLITS,
    add_fanout_args,
    add_seed_args,
    fanout_config,
    non_negative_float,
    positive_int,
    seeds_of,
    write_json,
)
from agent.errors import UsageError

DEFAULT_OUT = Path("data/demos")


def register(sub: argparse._SubParsersAction) -> None:
    group = sub.add_parser("demos", help="collect and inspect keyframe demonstrations (scripted experts)")
    commands = group.add_subparsers(dest="demos_command", metavar="COMMAND", required=True)
    collect = commands.add_parser(
        "collect", help="run expert episodes and keep the successful demonstrations",
        description="Run expert episodes per skill over --seeds (or --seed, --episodes), keep those the "
                    "world's success check passes in <out>/<skill>.h5; resumable (seeds already attempted, "
                    "as <out>/<skill>.attempts.jsonl records, are skipped).")
    collect.add_argument("--skill", required=True, help="an expert skill name, or 'all'")
    add_seed_args(collect, seed=0, episodes=12, per="per skill")
    collect.add_argument("--split", choices=SPLITS, default="seen", help="apartment split (default seen)")
    collect.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    collect.add_argument("--demos", type=positive_int, default=None,
                         help="stop a skill once its file holds this many demos")
    collect.add_argument("--wheel-grip", type=non_negative_float, default=None, metavar="KV",
                         help="the base wheels' sideways grip, N s/m (StretchConfig.base_lateral_kv, default "
                              "its default; 0: off, as the shipped baselines' demos were collected)")
    collect.add_argument("--json", type=Path, default=None, help="also write the per-skill summary as JSON")
    add_fanout_args(collect, records=False)
    collect.set_defaults(handler=_collect)
    show = commands.add_parser("show", help="draw an episode (cloud, mask, interaction point, keyframes) to PNG")
    show.add_argument("file", type=Path, help="a demo file (.h5)")
    show.add_argument("--episode", default=None, help="episode name (default: the first)")
    show.add_argument("--out", type=Path, default=None, help="PNG path (default: next to the file)")
    show.set_defaults(handler=_show)


def _skills(name: str) -> list[str]:
    from worlds.experts import EXPERTS

    if name == "all":
        return list(EXPERTS)
    if name not in EXPERTS:
        raise UsageError(f"unknown skill {name!r}; accepted: all, {', '.join(EXPERTS)}")
    return [name]


def _attempted(log: Path) -> dict[int, dict]:
    out = {}
    if log.is_file():
        for line in log.read_text().splitlines():
            if line.strip():
                record = json.loads(line)
                out[int(record["seed"])] = record
    return out


def _collect(args: argparse.Namespace) -> int:
    skills = _skills(args.skill)
    seeds = seeds_of(args)
    fan = fanout_config(args)
    from agent.demo_collection import CollectionConfig, DemoEpisodes
    from agent.seeds import block_label
    from worlds.stretch import StretchConfig

    robot = StretchConfig() if args.wheel_grip is None else StretchConfig(base_lateral_kv=args.wheel_grip)
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out} exists and is not a folder")
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"demos: seeds {seeds.start}:{seeds.stop} ({len(seeds)} per skill), split {args.split}, "
          f"block {block_label(args.split, seeds)}, {len(skills)} skill(s)")
    summary = {}
    for skill in skills:
        runner = DemoEpisodes(CollectionConfig(skill=skill, split=args.split, robot=robot))
        summary[skill] = _collect_skill(runner, args, seeds, fan)
        s = summary[skill]
        per_demo = f"{s['seconds_per_demo']:.1f} s/demo" if s["seconds_per_demo"] else "no demo"
        print(f"{skill}: {s['successes']}/{s['attempts']} succeeded ({per_demo}); {s['demos_in_file']} demos in "
              f"{s['file']}")
    if args.json is not None:
        write_json(args.json, summary)
    return 0


def _collect_skill(runner, args: argparse.Namespace, seeds: range, fan) -> dict:
    """One skill's episodes over ``seeds``, fanned out as ``fan`` says; kept in seed order.

    Results are written in seed order (a result that finishes before an earlier seed's waits
    for it), so the file holds the same demos whatever the number of workers, and ``--demos N``
    stops at the first N successful seeds as a serial run does. On Ctrl-C every finished result
    is written.
    """
    from agent.demo_collection import episode_name
    from agent.fanout import FanoutConfig, run_jobs
    from skills.slap.demos import DemoFile

    skill = runner.config.skill
    path, log = args.out / f"{skill}.h5", args.out / f"{skill}.attempts.jsonl"
    attempted = _attempted(log)
    with DemoFile(path, "a") as demos:
        todo = [s for s in seeds if s not in attempted and episode_name(skill, s) not in demos]
        waiting: dict[int, dict] = {}
        order = list(todo)

        def full() -> bool:
            return args.demos is not None and len(demos) >= args.demos

        def keep(result: dict) -> None:
            if full():
                return
            if result["demo"] is not None:
                demos.write(episode_name(skill, result["seed"]), result["demo"])
            record = {k: v for k, v in result.items() if k not in ("demo", "key")}
            with log.open("a") as f:
                f.write(json.dumps(record) + "\n")
            attempted[result["seed"]] = record

        def finished(result: dict) -> None:
            waiting[result["seed"]] = result
            while order and order[0] in waiting:
                keep(waiting.pop(order.pop(0)))

        if not full() and todo:
            jobs = runner.jobs(todo)
            config = FanoutConfig(workers=fan.workers, ray_address=fan.ray_address, progress=fan.progress)
            try:
                run_jobs(runner, jobs, config, "", finished, label=skill, stop=full)
            finally:
                for seed in sorted(waiting):
                    keep(waiting.pop(seed))
        records = [attempted[s] for s in seeds if s in attempted]
        done = [r for r in records if r["success"]]
        return {"attempts": len(records), "successes": len(done), "demos_in_file": len(demos),
                "success_rate": len(done) / len(records) if records else 0.0,
                "seconds_per_demo": (sum(r["wall_seconds"] for r in records) / len(done)) if done else None,
                "file": str(path)}


# ---- show ----------------------------------------------------------------------------------------
def _show(args: argparse.Namespace) -> int:
    from skills.slap.demos import DemoFile

    try:
        demos = DemoFile(args.file, "r")
    except (OSError, ValueError) as err:
        raise UsageError(f"cannot read demo file {args.file}: {err}") from None
    with demos:
        names = demos.names()
        if not names:
            raise UsageError(f"{args.file} holds no episodes")
        name = args.episode or names[0]
        if name not in demos:
            raise UsageError(f"no episode {name!r} in {args.file}; it has: {', '.join(names[:20])}")
        demo = demos.read(name)
    out = args.out or args.file.with_name(f"{args.file.stem}__{name.replace('/', '__')}.png")
    out.parent.mkdir(parents=True, exist_ok=True)
    render_demo(demo).save(out)
    print(f"{name}: {demo.skill}, {demo.num_keyframes} keyframes, {len(demo.cloud)} points "
          f"({int(demo.mask.sum())} masked); wrote {out}")
    return 0


def _project(points: np.ndarray, view: str) -> np.ndarray:
    """2-D image-plane coordinates (right, up) of base-frame points for a view."""
    if view == "top":
        return points[:, :2]
    yaw, pitch = math.radians(-60.0), math.radians(35.0)
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = c * points[:, 0] - s * points[:, 1], s * points[:, 0] + c * points[:, 1]
    return np.stack([x, points[:, 2] * math.cos(pitch) + y * math.sin(pitch)], axis=1)


def render_demo(demo, size: int = 560):
    """A PIL image: top-down and oblique views of the demo's cloud (masked points red), the
    interaction point (yellow) and the keyframes (numbered; green open, red closed) with the
    gripper's pointing direction."""
    from PIL import Image, ImageDraw

    from worlds.geometry import pose_matrix

    xyz = demo.cloud.xyz.astype(float)
    rgb = demo.cloud.rgb.astype(float)
    if rgb.max() <= 1.0:
        rgb = rgb * 255.0
    mask = demo.mask
    centre = demo.interaction_point.astype(float)
    near = np.linalg.norm(xyz - centre, axis=1) < 1.5
    xyz, rgb, mask = xyz[near], rgb[near], mask[near]
    colours = 0.6 * rgb + 40
    colours[mask] = [230, 40, 40]
    axes = np.array([pose_matrix(p, q)[:3, 0] for p, q in zip(demo.positions, demo.quaternions, strict=True)])
    image = Image.new("RGB", (2 * size, size + 30), (20, 20, 24))
    draw = ImageDraw.Draw(image)
    for panel, view in enumerate(("top", "oblique")):
        everything = np.concatenate([xyz, demo.positions, centre[None]])
        flat = _project(everything, view)
        lo, hi = flat.min(axis=0), flat.max(axis=0)
        scale = (size - 40) / max(float(np.max(hi - lo)), 1e-6)

        def px(p2, panel=panel, lo=lo, hi=hi, scale=scale):
            u = 20 + (p2[..., 0] - lo[0]) * scale + panel * size
            v = size - 20 - (p2[..., 1] - lo[1]) * scale
            return np.stack([u, v], axis=-1)

        pts = px(_project(xyz, view))
        order = np.argsort(_project(xyz, view)[:, 1]) if view == "oblique" else np.argsort(xyz[:, 2])
        for i in order:
            u, v = pts[i]
            draw.point((float(u), float(v)), fill=tuple(int(c) for c in colours[i]))
        kf = px(_project(demo.positions.astype(float), view))
        tips = px(_project(demo.positions + 0.06 * axes, view))
        draw.line([tuple(map(float, p)) for p in kf], fill=(120, 160, 255), width=2)
        for k, ((u, v), tip) in enumerate(zip(kf, tips, strict=True)):
            colour = (240, 60, 60) if demo.gripper[k] >= 0.5 else (60, 220, 90)
            draw.line([(float(u), float(v)), tuple(map(float, tip))], fill=colour, width=2)
            draw.ellipse([u - 5, v - 5, u + 5, v + 5], outline=colour, width=2)
            draw.text((float(u) + 7, float(v) - 7), str(k), fill=(255, 255, 255))
        cu, cv = px(_project(centre[None], view))[0]
        draw.ellipse([cu - 7, cv - 7, cu + 7, cv + 7], outline=(255, 220, 0), width=3)
        draw.text((panel * size + 10, 8), "top-down (base frame)" if view == "top" else "oblique", fill=(200, 200, 200))
    draw.text((10, size + 8), f"{demo.skill}: \"{demo.instruction}\"  seed {demo.seed}  "
              f"{demo.num_keyframes} keyframes (green open, red closed), yellow = interaction point, "
              f"red points = mask", fill=(220, 220, 220))
    return image


__all__ = ["register", "render_demo"]
