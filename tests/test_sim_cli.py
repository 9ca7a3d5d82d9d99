"""`studkit simulate`, `studkit plot` and `studkit plot-map` through a studkit command group."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np
import pytest
from click.testing import CliRunner, Result

from studkit.cli import StudkitGroup
from studkit.cli import plot as plot_cli
from studkit.cli import simulate as simulate_cli
from studkit.convert import ConvertOptions, convert
from studkit.profiles import Profile
from studkit.sim.simlog import read_simlog_data
from studkit.splits import SplitMethod, SplitSettings

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "aria-maps"
PNG = b"\x89PNG\r\n\x1a\n"


@click.group(cls=StudkitGroup)
def cli() -> None:
    """The simulator's commands as the studkit group will carry them."""


for _cmd in (simulate_cli.command, plot_cli.command, plot_cli.map_command):
    cli.add_command(_cmd)


def run(*args: Any) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def one_line_error(result: Result, *fragments: str) -> str:
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("studkit: error: "), result.stderr
    assert "Traceback" not in result.output
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def test_simulate_simlog_and_plot_map(tmp_path: Path) -> None:
    out = tmp_path / "run.jsonl"
    r = run("simulate", "--minutes", 0.5, "--seed", 2, "-o", out)
    assert r.exit_code == 0, r.output
    assert "simulated 300 ticks (0.5 min) on corridor" in r.output
    assert len(read_simlog_data(out)) == 300
    again = run("simulate", "--minutes", 0.5, "-o", out)
    one_line_error(again, str(out), "--overwrite")
    png = tmp_path / "map.png"
    r = run("plot-map", "corridor", "--log", out, "-o", png)
    assert r.exit_code == 0, r.output
    assert png.read_bytes().startswith(PNG)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.png", "run.jsonl"]


def test_simulate_bag_then_plot_instances(tmp_path: Path, p3dx: Profile) -> None:
    bag = tmp_path / "rec" / "sim.bag"
    r = run("simulate", "--minutes", 0.5, "--format", "ros1", "-o", bag)
    assert r.exit_code == 0, r.output
    ds = tmp_path / "ds"
    convert([bag.parent], ds, ConvertOptions(p3dx, split=SplitSettings(method=SplitMethod.RANDOM)))
    for view in ("2d", "3d"):
        png = tmp_path / f"fig-{view}.png"
        r = run("plot", ds, "--random", 2, "--view", view, "-o", png)
        assert r.exit_code == 0, r.output
        assert png.read_bytes().startswith(PNG)
    r = run("plot", ds, "--instance", "sim/100", "-o", tmp_path / "one.png")
    assert r.exit_code == 0, r.output
    one_line_error(run("plot", ds, "--instance", "sim/1", "-o", tmp_path / "x.png"), "'sim/1'")
    assert not (tmp_path / "x.png").exists()


@pytest.mark.skipif(not REFERENCE.is_dir(), reason="no reference maps")
def test_reference_map_plots_but_has_no_route(tmp_path: Path) -> None:
    png = tmp_path / "maze.png"
    r = run("plot-map", REFERENCE / "Maze_2.map", "-o", png)
    assert r.exit_code == 0, r.output
    assert png.read_bytes().startswith(PNG)
    r = run("simulate", "--map", REFERENCE / "Maze_2.map", "-o", tmp_path / "m.jsonl")
    one_line_error(r, "Maze_2.map", "no route")
    # Commands can be replayed on it: 1 m/s east from the origin into the wall at x = 1 m ...
    csv = tmp_path / "north.csv"
    csv.write_text("".join(f"{k / 10:.1f},1.0,0.0\n" for k in range(20)), encoding="utf-8")
    out = tmp_path / "m.jsonl"
    r = run("simulate", "--map", REFERENCE / "Maze_2.map", "--driver", "replay", "--replay", csv,
            "--start", "0,0,0", "-o", out)  # fmt: skip
    assert r.exit_code == 0, r.output
    log = read_simlog_data(out)
    assert log.collision.any() and log.pose is not None
    # ... and after the collision (the front, 0.21 m ahead, at x = 1) it starts again there.
    k = int(np.flatnonzero(log.collision)[0])
    assert log.pose[k][0] == pytest.approx(0.8, abs=0.05)
    assert log.pose[k + 1].tolist() == pytest.approx([0.0, 0.0, 0.0])
    one_line_error(run("simulate", "--start", "1,2", "-o", tmp_path / "s.jsonl"), "X,Y,DEG")


def test_bad_inputs_are_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.map"
    bad.write_text("2D-Map\nLINES\n1 2 three 4\n", encoding="utf-8")
    one_line_error(run("plot-map", bad, "-o", tmp_path / "b.png"), f"{bad}: line 3")
    one_line_error(run("simulate", "--map", bad, "-o", tmp_path / "b.jsonl"), f"{bad}: line 3")
    one_line_error(run("simulate", "--recovery", 2, "-o", tmp_path / "c.jsonl"), "--recovery")
    one_line_error(run("simulate", "--driver", "replay", "-o", tmp_path / "d.jsonl"), "--replay")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.map"]
