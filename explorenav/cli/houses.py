"""`explorenav houses`: generate, summarise and draw procedural houses."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from explorenav.cli.common import check_out, console, fail, progress_console
from explorenav.config import DEFAULT_HOUSE_ROOT

houses_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Generate, summarise and draw procedural houses.")


@houses_app.command("generate")
def houses_generate(
    split: str = typer.Option(..., help="train or test"),
    count: int = typer.Option(20, help="number of houses"),
    seed: int = typer.Option(0, help="base seed; house k of a split always gets the same house"),
    out: Optional[Path] = typer.Option(None, help=f"output folder [default: {DEFAULT_HOUSE_ROOT}/SPLIT]"),
) -> None:
    """Write one JSON file per house; the same arguments always give byte-identical files."""
    from rich.progress import track

    from explorenav.houses.generate import SPLITS, generate_house
    from explorenav.io import canonical_json, write_text_atomic

    if split not in SPLITS:
        fail(f"--split must be one of {', '.join(SPLITS)}, got {split!r}")
    if count < 1:
        fail(f"--count must be at least 1, got {count}")
    if seed < 0:
        fail(f"--seed must be non-negative, got {seed}")
    out = out or Path(DEFAULT_HOUSE_ROOT) / split
    check_out(out, "folder")
    areas = []
    for i in track(range(count), description=f"generating {split} houses", console=progress_console, transient=True):
        house = generate_house(split, i, seed)
        write_text_atomic(out / f"{house.id}.json", canonical_json(house.to_json_dict()))
        areas.append(house.meta.traversable_area_m2)
    console.print(f"wrote {count} {split} houses to {out} (mean traversable area {sum(areas) / count:.1f} m²)")


def _house_stats(directory: Path) -> dict:
    """Areas measured from each house's geometry (the simulator's raster), not read from its file."""
    from explorenav.houses.raster import house_raster
    from explorenav.houses.schema import house_files, load_house

    houses = [load_house(p) for p in house_files(directory)]
    areas = [round(house_raster(h).traversable_area_m2(), 2) for h in houses]
    rooms = [len(h.rooms) for h in houses]
    return {
        "dir": str(directory),
        "count": len(houses),
        "area_mean_m2": round(sum(areas) / len(areas), 2),
        "area_min_m2": min(areas),
        "area_max_m2": max(areas),
        "rooms_mean": round(sum(rooms) / len(rooms), 2),
        "rooms_min": min(rooms),
        "rooms_max": max(rooms),
        "houses": {h.id: {"area_m2": a, "rooms": len(h.rooms), "furniture": len(h.furniture)} for h, a in zip(houses, areas)},
    }


@houses_app.command("stats")
def houses_stats(directory: Path = typer.Argument(..., metavar="DIRECTORY", help="folder of house files"), as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """A folder of houses: how many, and their traversable area and room count (mean, min, max); --json also gives each house's."""
    stats = _house_stats(directory)
    if as_json:
        print(json.dumps(stats, indent=1))
        return
    t = Table(title=f"houses in {directory}")
    for col in ("count", "mean area m²", "min area m²", "max area m²", "rooms (mean, min–max)"):
        t.add_column(col)
    t.add_row(
        str(stats["count"]),
        f"{stats['area_mean_m2']:.1f}",
        f"{stats['area_min_m2']:.1f}",
        f"{stats['area_max_m2']:.1f}",
        f"{stats['rooms_mean']:.1f} ({stats['rooms_min']}–{stats['rooms_max']})",
    )
    console.print(t)


@houses_app.command("show")
def houses_show(house: Path = typer.Argument(..., metavar="HOUSE", help="house file"), out: Path = typer.Option(..., help="PNG to write")) -> None:
    """Draw the top-down layout to scale: white traversable, black occupied, grey outside the house, each room's type."""
    from explorenav.houses.schema import load_house
    from explorenav.houses.topdown import write_house_figure

    check_out(out, "file")
    write_house_figure(load_house(house), out)
    console.print(f"wrote {out}")


@houses_app.command("schema")
def houses_schema() -> None:
    """Print the JSON Schema of house files (what a hand-written house must follow; docs/python.md)."""
    from explorenav.houses.json_schema import house_json_schema

    print(json.dumps(house_json_schema(), indent=1))
