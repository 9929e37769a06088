"""What a set of figures was drawn from: the digest of every file `explorenav figures` reads.

`explorenav figures` writes OUT/inputs.json; a study counts its figures job as
done while the digests still match (explorenav.study.jobs).
"""

from __future__ import annotations

from pathlib import Path

from explorenav.io import file_sha256

INPUTS_FILE = "inputs.json"


def figure_inputs(results: Path, houses: Path, runs: list[Path]) -> dict[str, str]:
    """{path: SHA-256} of the results summaries, the training logs and the house files, sorted by path."""
    files = [*Path(results).glob("*/*/summary.json"), *Path(houses).glob("train/*.json"), *Path(houses).glob("test/*.json")]
    for root in runs:
        files += [*Path(root).glob("*/ppo/metrics.csv"), *Path(root).glob("*/bc/metrics.csv")]
    return {str(p): file_sha256(p) for p in sorted(set(files))}
