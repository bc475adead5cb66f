"""Contacts per episode of each method, per level, from a finished protocol run.

    python benchmarks/contacts.py DIR [DIR ...] [--causes]

``DIR`` is the output directory of ``anchor bench paper --out DIR`` (its ``traces/`` hold one
JSON Lines trace per trial, the end record carrying the simulator's ground-truth contacts). For
each method and level this prints the ground-truth contacts per episode (base and arm with the
scene, :func:`anchor.sim.contacts`), the episodes with any contact, and the method's own view
beside it (failures of kind ``collision`` it reported). With ``--causes`` every contact is listed
with the action that was running when it happened (the last cycle started before its time), the
body part and what it hit: the list to trace each contact to its cause.

:func:`contacts_by_method` is the function other benchmarks call (``bench_reliability.py``).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from anchor.trace import episode_contacts, metrics, read_jsonl


def _trials(out_dir: Path) -> list[Mapping[str, Any]]:
    report = json.loads((out_dir / "report.json").read_text(encoding="utf-8"))
    return list(report["trials"])


def contacts_by_method(out_dir: str | Path) -> dict[str, dict[str, dict[str, Any]]]:
    """``{method: {level | "overall": {episodes, contacts, per_episode, with_contact, reported}}}``.

    Every number is recomputed from the stored traces through :func:`anchor.trace.metrics`.
    """
    out = Path(out_dir)
    groups: dict[str, dict[str, list[Any]]] = {}
    for trial in _trials(out):
        records = read_jsonl(out / trial["trace"])
        by_level = groups.setdefault(trial["method"], {})
        by_level.setdefault(str(trial["level"]), []).append(records)
        by_level.setdefault("overall", []).append(records)
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for method, by_level in groups.items():
        table[method] = {}
        for level, episodes in sorted(by_level.items()):
            m = metrics(episodes)
            table[method][level] = {
                "episodes": m.episodes,
                "contacts": m.contacts,
                "per_episode": m.contacts_per_episode,
                "with_contact": sum(bool(episode_contacts(e)) for e in episodes),
                "reported": m.reported_collisions,
            }
    return table


def contact_causes(out_dir: str | Path) -> list[dict[str, Any]]:
    """Every contact of the run with its trial, the action running at the time, part and element."""
    out = Path(out_dir)
    rows = []
    for trial in _trials(out):
        records = read_jsonl(out / trial["trace"])
        cycles = [r for r in records if r.kind == "cycle"]
        for c in episode_contacts(records) or ():
            running = [r for r in cycles if r.t <= float(c["t"])]
            action = running[-1].action if running else ""
            rows.append(
                {
                    "trial": trial["key"],
                    "method": trial["method"],
                    "level": trial["level"],
                    "t": float(c["t"]),
                    "action": action,
                    "part": c["part"],
                    "with": c["with"],
                }
            )
    return rows


def _fmt(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def render(table: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> str:
    """A Markdown table: contacts per episode (total; episodes with contact; reported)."""
    levels = sorted({lv for t in table.values() for lv in t if lv != "overall"})
    cols = [*levels, "overall"]
    lines = [
        "| method | " + " | ".join(f"L{lv}" if lv != "overall" else lv for lv in cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]
    for method, by_level in table.items():
        cells = []
        for lv in cols:
            e = by_level.get(lv)
            if e is None:
                cells.append("–")
                continue
            cells.append(
                f"{_fmt(e['per_episode'])} ({e['contacts']}/{e['episodes']}; "
                f"{e['with_contact']} ep.; reported {e['reported']})"
            )
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dirs", nargs="+", type=Path, help="anchor bench paper output dirs")
    parser.add_argument("--causes", action="store_true", help="list every contact")
    args = parser.parse_args(argv)
    for d in args.dirs:
        print(f"## {d}\n\ncontacts per episode (contacts/episodes; episodes with any; reported)\n")
        print(render(contacts_by_method(d)))
        if args.causes:
            rows = contact_causes(d)
            print("\nby method, action and part:")
            counts = Counter(
                (r["method"], r["action"].split(" ")[0].lstrip("("), r["part"].split(" ")[0])
                for r in rows
            )
            for (method, action, part), n in sorted(counts.items()):
                print(f"  {method:20s} {action:10s} {part:5s} {n}")
            print()
            for r in rows:
                print(
                    f"  {r['trial']:40s} t={r['t']:7.1f} {r['action']:32s} "
                    f"{r['part']} hit {r['with']}"
                )
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
