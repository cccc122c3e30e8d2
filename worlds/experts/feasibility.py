"""How often each expert can set its task up: a measure of the apartments, not of the experts.

An expert's setup fails when the apartment leaves it no standoff (e.g. a chair beside a fridge's
handle side: no base pose follows the door's arc). Such scenes can be solved by no policy, so
this count bounds every success rate measured on them, and it is what the generator's working
clearances before hinged doors are judged by.

    python -m worlds.experts.feasibility --split unseen --seeds 100:120 [--skills a,b]
"""

from __future__ import annotations

import argparse
import sys
import zlib

import numpy as np

from worlds.experts import EXPERTS
from worlds.world import make

DOOR_SKILLS = ("open_fridge", "open_cabinet", "close_fridge", "close_cabinet")


def setup_rng(skill: str, seed: int) -> np.random.Generator:
    """The generator demo collection seeds an expert with, so counts match collection."""
    return np.random.default_rng([seed, zlib.crc32(skill.encode())])


def count_setups(skill: str, split: str, seeds: range) -> tuple[int, list[tuple[int, str]]]:
    """(how many seeds the expert could set up, [(seed, why not)] for the others)."""
    expert = EXPERTS[skill]
    ok, failures = 0, []
    for seed in seeds:
        world = make(seed=seed, split=split, render_gripper_camera=False)
        try:
            expert.setup(world, setup_rng(skill, seed))
            ok += 1
        except RuntimeError as err:
            failures.append((seed, str(err)))
        finally:
            world.close()
    return ok, failures


def _seeds(text: str) -> range:
    try:
        lo, hi = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must be START:STOP (e.g. 100:120), got {text!r}") from None
    if hi <= lo:
        raise argparse.ArgumentTypeError(f"seeds must have START < STOP, got {text!r}")
    return range(lo, hi)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m worlds.experts.feasibility", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", choices=("seen", "unseen"), default="unseen")
    parser.add_argument("--seeds", type=_seeds, default=range(100, 120), help="START:STOP (default 100:120)")
    parser.add_argument("--skills", default=",".join(DOOR_SKILLS),
                        help=f"comma-separated expert skills (default the door skills); known: {', '.join(EXPERTS)}")
    args = parser.parse_args(argv)
    skills = [s.strip() for s in args.skills.split(",") if s.strip()]
    unknown = [s for s in skills if s not in EXPERTS]
    if unknown or not skills:
        print(f"error: unknown skills {unknown}; known: {', '.join(EXPERTS)}", file=sys.stderr)
        return 2
    for skill in skills:
        ok, failures = count_setups(skill, args.split, args.seeds)
        print(f"{skill:20s} {ok}/{len(args.seeds)} set up"
              + (f"; failed seeds {[s for s, _ in failures]}" if failures else ""), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
