"""studkit's corridor map: a closed loop through the scenes a robot meets indoors.

`python -m studkit.sim.corridor [-o FILE]` writes `studkit/maps/corridor.map` (the shipped file is
exactly what this writes; a test checks it). The loop is laid as a drive, piece by piece with
:class:`~studkit.sim.mapbuild.Turtle`: straight corridors 1.6 to 3 m wide, corners both ways,
T-junctions and crossings passed or turned at, doors opened into the corridor and into rooms,
niches, cabinets, a pillar, a dead end with a turn-around, two halls, narrowings and an S-bend.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from studkit.sim.mapbuild import Plan, Turtle, render_aria

__all__ = ["TITLE", "corridor_plan", "main"]

TITLE = "studkit corridor loop"


def corridor_plan() -> Plan:
    """The plan of the bundled corridor map (start at the origin, heading east)."""
    t = Turtle(width=2.0)
    t.plan.home = (0.0, 0.0, 0.0)

    # South side, heading east: the 2 m corridor with side features, then 3 m wide.
    with t.scene("straight-2.0m", "straight corridor, 2.0 m wide"):
        t.straight(10.0, 2.0)
    with t.scene("niche-left", "a 1.2 m recess in the left wall"):
        t.straight(6.0)
        t.niche("left", 2.4, 1.2, 0.6)
    with t.scene("t-junction-pass-right", "a side corridor opens on the right; go straight on"):
        t.straight(2.0)
        t.junction(right=4.0, arm=2.0)
        t.straight(2.0)
    with t.scene("niche-right", "a 1.2 m recess in the right wall"):
        t.straight(6.0)
        t.niche("right", 2.4, 1.2, 0.6)
    with t.scene("crossing-straight", "a four-way crossing; go straight on"):
        t.straight(2.0)
        t.junction(left=4.0, right=4.0, arm=2.0)
        t.straight(2.0)
    with t.scene("widening", "the corridor widens from 2.0 to 3.0 m"):
        t.straight(3.0)
        t.straight(3.0, 3.0)
    with t.scene("straight-3.0m", "straight corridor, 3.0 m wide"):
        t.straight(10.0)
    with t.scene("cabinet-right", "a cabinet 0.6 m deep against the right wall"):
        t.straight(8.0, shift=(3.0, 4.5, 0.35, 1.5))
        t.cabinet("right", 3.0, 1.5, 0.6)
    with t.scene("pillar-in-corridor", "a 0.4 m pillar in the middle of the corridor"):
        t.straight(8.0, shift=(3.6, 4.4, 0.8, 1.8))
        t.post(4.0, 0.0)
    with t.scene("corner-left-3.0m", "left corner, 3.0 m corridor"):
        t.turn("left")

    # East side, heading north: a dead end, a jog, and the narrow part.
    with t.scene("dead-end", "a corridor ends 6 m on; turn around and take the side arm"):
        t.straight(2.0)
        t.dead_end("right", depth=6.0, arm=2.0)
    with t.scene("corner-left-2.0m", "left corner, 2.0 m corridor"):
        t.straight(3.0)
        t.turn("left")
    with t.scene("narrowing", "the corridor narrows from 2.0 to 1.6 m"):
        t.straight(3.0)
        t.straight(3.0, 1.6)
    with t.scene("straight-1.6m", "straight corridor, 1.6 m wide"):
        t.straight(10.0)
    with t.scene("corner-right-1.6m", "right corner, 1.6 m corridor"):
        t.turn("right")
    with t.scene("corner-left-1.6m", "left corner, 1.6 m corridor"):
        t.straight(2.0)
        t.turn("left")
    with t.scene("door-frame", "a 1.2 m wide passage through a cross wall"):
        t.straight(3.0, 2.5)
        t.straight(0.3, 1.2)
        t.straight(3.0, 2.5)
    with t.scene("door-open-left", "a door on the left opened into the corridor"):
        t.straight(7.0)
        t.door("left", 3.0, leaf="corridor")
    with t.scene("door-open-right", "a door on the right opened into the corridor"):
        t.straight(7.0)
        t.door("right", 3.0, leaf="corridor")
    with t.scene("doorway-left", "an open door on the left into a room"):
        t.straight(6.0)
        t.door("left", 2.5, leaf="room")
    with t.scene("doorway-right", "an open door on the right into a room"):
        t.straight(6.0)
        t.door("right", 2.5, leaf="room")
    with t.scene("straight-2.5m", "straight corridor, 2.5 m wide"):
        t.straight(10.0)
    with t.scene("t-junction-turn-left", "the corridor ends at a T; turn left"):
        t.turn("left", stub=4.0)

    # North side, heading west: junction, two halls, an S-bend.
    with t.scene("t-junction-pass-left", "a side corridor opens on the left; go straight on"):
        t.straight(2.0)
        t.junction(left=4.0, arm=2.0)
        t.straight(2.0)
    with t.scene("hall-open", "an open hall 10 m x 8 m, crossed diagonally"):
        t.straight(2.0)
        t.hall(10.0, 8.0, via=[(3.0, 1.5), (7.0, -1.5)])
        t.straight(2.0)
    with t.scene("hall-pillars", "a hall with a row of pillars, driven as a slalom"):
        t.straight(2.0)
        t.hall(
            12.0,
            8.0,
            via=[
                (1.5, 0.0),
                (3.0, 1.6),
                (4.5, 0.0),
                (6.0, -1.6),
                (7.5, 0.0),
                (9.0, 1.6),
                (10.5, 0.0),
            ],
            pillars=((3.0, 0.0), (6.0, 0.0), (9.0, 0.0)),
        )
        t.straight(2.0)
    with t.scene("s-bend", "a right corner and a left corner 1.5 m apart"):
        t.straight(2.0, 2.0)
        t.turn("right")
        t.straight(1.5)
        t.turn("left")
    with t.scene("lobby", "recesses on both sides, like a lift lobby"):
        t.straight(8.0, 2.5)
        t.niche("left", 2.0, 3.0, 1.0)
        t.niche("right", 3.0, 3.0, 1.0)
    with t.scene("cabinet-left", "a cabinet 0.5 m deep against the left wall"):
        t.straight(7.0, shift=(3.0, 4.2, -0.3, 1.5))
        t.cabinet("left", 3.0, 1.2, 0.5)
    with t.scene("t-junction-turn-right", "the corridor ends at a T; turn right"):
        t.turn("right", stub=4.0)
    with t.scene("crossing-turn-left", "a four-way crossing; turn left"):
        t.straight(4.0)
        t.turn("left", stub=4.0, ahead=4.0)
    with t.scene("door-closed-left", "a closed door in a shallow recess on the left"):
        t.straight(6.0)
        t.niche("left", 2.5, 1.0, 0.15)
    with t.scene("door-closed-right", "a closed door in a shallow recess on the right"):
        t.straight(6.0)
        t.niche("right", 2.5, 1.0, 0.15)
    with t.scene("corner-left-2.5m", "left corner, 2.5 m corridor"):
        t.straight(8.0)
        t.turn("left")

    # West side, heading south, and the way home.
    with t.scene("straight-long", "a long plain corridor, 2.0 m wide"):
        t.straight(24.0, 2.0)
    with t.scene("crossing-wide", "a crossing with a 3 m wide corridor; go straight on"):
        t.straight(2.0)
        t.junction(left=5.0, right=5.0, arm=3.0)
        t.straight(2.0)
    with t.scene("corner-right-2.0m", "right corner, 2.0 m corridor"):
        t.straight(4.0)
        t.turn("right")
    with t.scene("corner-left-2.0m-west", "left corner, 2.0 m corridor, after a right one"):
        t.straight(3.0)
        t.turn("left")
    with t.scene("straight-2.0m-west", "straight corridor, 2.0 m wide"):
        t.straight((t.y - 1000) / 1000)
    with t.scene("corner-left-home", "left corner towards the start"):
        t.turn("left")
    with t.scene("home-stretch", "straight corridor back to the start"):
        t.straight(-t.x / 1000)
    if (t.x, t.y, t.heading) != (0, 0, 0):
        msg = f"the loop does not close: it ends at ({t.x}, {t.y}) mm, heading {t.heading}"
        raise AssertionError(msg)
    t.check_separation()
    t.check_scenes()
    return t.plan


def render(plan: Plan | None = None) -> str:
    """The ARIA text of the corridor map."""
    return render_aria(plan or corridor_plan(), title=TITLE)


def main(argv: list[str] | None = None) -> int:
    default = Path(__file__).resolve().parents[1] / "maps" / "corridor.map"
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=default)
    args = parser.parse_args(argv)
    args.output.write_text(render(), encoding="utf-8")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
