"""The dataset card (README.md): Hugging Face YAML front matter plus a short description.

The front matter's `configs` lists each split's shards, so the `datasets` library can read the
folder as it is.
"""

from __future__ import annotations

import json
from typing import Any

SIZE_CATEGORIES = [
    (1_000, "n<1K"),
    (10_000, "1K<n<10K"),
    (100_000, "10K<n<100K"),
    (1_000_000, "100K<n<1M"),
    (10_000_000, "1M<n<10M"),
]


def size_category(n: int) -> str:
    for bound, name in SIZE_CATEGORIES:
        if n < bound:
            return name
    return "n>10M"


def _yaml_list(items: list[str], indent: int) -> str:
    pad = " " * indent
    return "".join(f"{pad}- {json.dumps(i)}\n" for i in items)


def render_card(meta: dict[str, Any]) -> str:
    """README.md text for a dataset described by `meta` (dataset.json)."""
    splits = meta["splits"]
    files = ""
    for split in ("train", "validation", "test"):
        shards = [s["path"] for s in splits[split]["shards"]]
        if shards:
            files += f"      - split: {split}\n        path:\n{_yaml_list(shards, 10)}"
    counts = meta["counts"]
    profile = meta["profile"]
    total = counts["instances_per_split"]
    leak = meta["split"]["method"] == "random"
    front = (
        "---\n"
        "license: other\n"
        "task_categories:\n- robotics\n"
        "tags:\n- ultrasonic\n- sonar\n- imitation-learning\n- studkit\n"
        f"size_categories:\n- {size_category(sum(total.values()))}\n"
        "configs:\n  - config_name: default\n    data_files:\n" + files + "---\n"
    )
    rows = "\n".join(f"| {k} | {v} |" for k, v in total.items())
    rejected = ", ".join(f"{k}: {v}" for k, v in counts["rejected"].items()) or "none"
    warning = (
        "\n> **Warning:** this dataset was split with `random`, the paper's protocol. Overlapping "
        "windows share raw samples between train, validation and test, so test scores are "
        "optimistic.\n"
        if leak
        else ""
    )
    return (
        front + f"\n# {meta['name']} {meta['version']}\n\n"
        f"Dynamic Spatio-Temporal (DST) instances of {meta['instance']['length']} consecutive "
        f"ultrasonic samples from a `{profile['name']}` robot "
        f"({len(profile['sensors'])} sensors at "
        f"{profile['rate_hz']} Hz), each paired with the driver's command, written by studkit "
        f"{meta['studkit_version']} in format {meta['format']['version']}.\n\n"
        f"| split | instances |\n|---|---|\n{rows}\n\n"
        f"Split method: `{meta['split']['method']}` (seed {meta['split']['seed']}).{warning}\n"
        f"Scans read: {counts['scans_read']}, accepted: {counts['accepted']}, "
        f"rejected: {rejected}.\n\n"
        "## Load\n\n```python\nimport studkit\n"
        'ds = studkit.load("PATH", view="3d", split="train")\n'
        "x, y = ds[0]\n```\n\n"
        "## Citation\n\n```bibtex\n@inproceedings{stud2020,\n  title = {Spatio-Temporal Ultrasonic "
        "Dataset: Learning Driving from Spatial and Temporal Ultrasonic Cues},\n"
        "  booktitle = {IEEE/RSJ International Conference on Intelligent Robots and Systems "
        "(IROS)},\n"
        "  year = {2020}\n}\n```\n"
    )
