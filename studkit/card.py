"""The dataset card (README.md): Hugging Face YAML front matter plus prose, from a template.

The card's data (front matter values, table rows) is computed here from dataset.json; the text
lives in `studkit/templates/card.md`. The front matter's `configs` lists each split's shards and
`dataset_info` their features, so the `datasets` library reads the folder as it is. Nothing here
reads the clock, so the same dataset.json always gives the same card.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from string import Template
from typing import Any

from studkit.constants import SPLITS

SIZE_CATEGORIES = [
    (1_000, "n<1K"),
    (10_000, "1K<n<10K"),
    (100_000, "10K<n<100K"),
    (1_000_000, "100K<n<1M"),
    (10_000_000, "1M<n<10M"),
]
TAGS = ("ultrasonic", "sonar", "mobile-robot", "imitation-learning", "spatio-temporal", "studkit")
STAT_COLUMNS = ("mean", "std", "min", "q01", "q50", "q99", "max")


def size_category(n: int) -> str:
    """The Hub's size bucket for n instances."""
    for bound, name in SIZE_CATEGORIES:
        if n < bound:
            return name
    return "n>10M"


@cache
def card_template() -> Template:
    text = resources.files("studkit.templates").joinpath("card.md").read_text("utf-8")
    return Template(text)


def _q(text: str) -> str:
    """A YAML scalar: JSON strings are valid YAML."""
    return json.dumps(text, ensure_ascii=False)


def _list_yaml(dtype: str, shape: list[int], pad: str) -> str:
    if len(shape) == 1:
        return f"{pad}list: {dtype}\n{pad}length: {shape[0]}\n"
    inner = _list_yaml(dtype, shape[1:], pad + "  ")
    return f"{pad}list:\n{inner}{pad}length: {shape[0]}\n"


def feature_yaml(name: str, dtype: str, shape: list[int], indent: int) -> str:
    """One `dataset_info.features` entry; a fixed shape becomes nested `list` with `length`."""
    pad = " " * indent
    head = f"{pad}- name: {_q(name)}\n"
    if not shape:
        return head + f"{pad}  dtype: {dtype}\n"
    return head + _list_yaml(dtype, shape, pad + "  ")


def _nonempty(meta: dict[str, Any]) -> list[str]:
    return [s for s in SPLITS if meta["splits"].get(s, {}).get("shards")]


def front_matter(meta: dict[str, Any]) -> str:
    """The YAML between the card's `---` lines."""
    splits = meta["splits"]
    used = _nonempty(meta)
    total = sum(int(splits[s]["rows"]) for s in used)
    out = f"license: {meta.get('license', 'other')}\n"
    out += f"pretty_name: {_q(meta['name'] + ' ' + meta['version'])}\n"
    out += "task_categories:\n- robotics\n"
    out += "tags:\n" + "".join(f"- {t}\n" for t in TAGS)
    out += f"size_categories:\n- {size_category(total)}\n"
    out += "configs:\n- config_name: default\n  data_files:\n"
    for s in used:
        out += f"  - split: {s}\n    path:\n"
        out += "".join(f"    - {_q(sh['path'])}\n" for sh in splits[s]["shards"])
    out += "dataset_info:\n  config_name: default\n  features:\n"
    for name, f in meta["fields"].items():
        out += feature_yaml(name, f["dtype"], list(f["shape"]), 2)
    out += "  splits:\n"
    nbytes = 0
    for s in used:
        size = sum(int(sh["bytes"]) for sh in splits[s]["shards"])
        nbytes += size
        out += f"  - name: {s}\n    num_bytes: {size}\n    num_examples: {splits[s]['rows']}\n"
    out += f"  download_size: {nbytes}\n  dataset_size: {nbytes}\n"
    return out


def _num(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _rows(rows: list[list[Any]]) -> str:
    return "\n".join("| " + " | ".join(_num(c) for c in r) + " |" for r in rows)


def _sensor_rows(profile: dict[str, Any]) -> str:
    keys = ("name", "x", "y", "heading_deg", "range_min", "range_max")
    return _rows([[s.get(k, "") for k in keys] for s in profile["sensors"]])


def _stats_rows(meta: dict[str, Any]) -> str:
    ranges = meta.get("statistics", {}).get("ranges")
    if not ranges or not ranges.get("mean"):
        return "| (no train instances) | | | | | | | |"
    names = [s["name"] for s in meta["profile"]["sensors"]]
    return _rows([[n, *(ranges[c][i] for c in STAT_COLUMNS)] for i, n in enumerate(names)])


def _split_note(meta: dict[str, Any]) -> str:
    sp = meta["split"]
    if sp["method"] == "random":
        return (
            "\n\n> **Warning:** this dataset was split with `random`, the paper's protocol. "
            "Overlapping windows share raw samples between train, validation and test, so test "
            "scores are optimistic; convert with `--split block` for an honest estimate."
        )
    if "block_size" in sp:
        return (
            f" Blocks of {sp['block_size']} consecutive instances go to one split each; "
            "instances whose window would overlap another split are dropped, so no raw sample is "
            "shared between splits."
        )
    return ""


def _history(meta: dict[str, Any]) -> str:
    notes = meta.get("release_notes") or "(no release notes)"
    lines = [f"- **{meta['version']}**: {notes}"]
    lines += [
        f"- **{h['version']}**: {h.get('release_notes', '')}" for h in meta.get("history", [])
    ]
    return "\n".join(lines)


def card_values(meta: dict[str, Any]) -> dict[str, str]:
    """Every placeholder of the card template, from dataset.json."""
    p, c, sp, sy = meta["profile"], meta["counts"], meta["split"], meta["sync"]
    shards = meta["splits"]
    split_rows = [
        [
            s,
            shards[s]["rows"],
            len(shards[s]["shards"]),
            sum(x["bytes"] for x in shards[s]["shards"]),
        ]
        for s in SPLITS
        if s in shards
    ]
    fields = [
        [
            f"`{k}`",
            f["dtype"],
            "×".join(map(str, f["shape"])) or "scalar",
            f.get("unit") or "",
            f.get("description", ""),
        ]
        for k, f in meta["fields"].items()
    ]
    return {
        "front_matter": front_matter(meta),
        "name": meta["name"],
        "version": meta["version"],
        "length": str(meta["instance"]["length"]),
        "stride": str(meta["instance"]["stride"]),
        "profile": p["name"],
        "profile_description": p.get("description", ""),
        "n_sensors": str(len(p["sensors"])),
        "rate_hz": _num(p["rate_hz"]),
        "label_kind": meta["labels"]["kind"]
        + (f" ({', '.join(meta['labels']['classes'])})" if meta["labels"].get("classes") else ""),
        "studkit_version": meta["studkit_version"],
        "format_name": meta["format"]["name"],
        "format_version": meta["format"]["version"],
        "domain": ", ".join(meta.get("domain", [])) or "unknown",
        "sensor_rows": _sensor_rows(p),
        "sync_method": sy["method"],
        "tolerance_s": _num(sy["tolerance_s"]),
        "time_source": sy["time_source"],
        "max_gap_s": _num(sy["max_gap_s"]),
        "split_method": sp["method"],
        "seed": str(sp["seed"]),
        "ratios": ", ".join(f"{k} {v}" for k, v in sp["ratios"].items()),
        "split_note": _split_note(meta),
        "split_rows": _rows(split_rows),
        "scans_read": str(c["scans_read"]),
        "accepted": str(c["accepted"]),
        "instances": str(c["instances"]),
        "dropped": str(c.get("dropped_for_leakage", 0)),
        "rejected_rows": _rows([[k, v] for k, v in c["rejected"].items()]) or "| none | 0 |",
        "field_rows": _rows(fields),
        "stats_split": meta.get("statistics", {}).get("split", "train"),
        "stats_rows": _stats_rows(meta),
        "history": _history(meta),
        "load_name": f"{meta['name']}=={meta['version']}",
    }


def render_card(meta: dict[str, Any]) -> str:
    """README.md text for a dataset described by `meta` (dataset.json)."""
    return card_template().substitute(card_values(meta))
