"""docs/python.md: every code block runs, in order, from a checkout whose houses are tiny."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import box_room, save, two_rooms

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "python.md"
BLOCK = re.compile(r"^```(\w*)\n(.*?)^```\n", re.M | re.S)


def blocks(text: str) -> list[tuple[str, str]]:
    """(language, code) of each fenced block, in order."""
    return BLOCK.findall(text)


def test_the_block_reader_finds_every_fence():
    text = GUIDE.read_text()
    assert len(blocks(text)) == text.count("```") // 2
    assert {lang for lang, _ in blocks(text)} == {"python", "bash", "json"}  # each kind is run below


def test_every_code_block_of_the_python_guide_runs(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")  # the [sb3] extra, part of the test extra
    import torch

    from explorenav.houses.schema import parse_house

    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    for split in ("test", "train"):
        save(two_rooms(), tmp_path / "data/houses" / split)
        save(box_room(), tmp_path / "data/houses" / split)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the SB3 example's networks on a shared machine: one thread is fastest
    namespace: dict = {"__name__": "__guide__"}
    try:
        for n, (lang, code) in enumerate(blocks(GUIDE.read_text())):
            where = f"docs/python.md block {n} ({lang})"
            if lang == "python":
                exec(compile(code, where, "exec"), namespace)
            elif lang == "bash":
                r = subprocess.run(["bash", "-euo", "pipefail", "-c", code], capture_output=True, text=True, timeout=600)
                assert r.returncode == 0, f"{where}: {r.stderr[-2000:]}"
            else:
                house = json.loads(code)
                assert parse_house(house, where).id and house == json.loads((ROOT / "examples/houses/two_rooms.json").read_text())
    finally:
        torch.set_num_threads(threads)
        sys.path[:] = [p for p in sys.path if p != "examples/agents"]
        sys.modules.pop("bump_turn", None)
    assert Path("results/coverage/BumpTurnAgent/summary.json").is_file() and Path("results/coverage/bump5/summary.json").is_file()
    assert Path("results/coverage/sb3-ppo_explorenav/summary.json").is_file()
    assert Path("runs/rollout_example/summary.json").is_file()
