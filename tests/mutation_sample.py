"""``make mutation``: mutmut on a seeded sample of the mutants of controller/ and envs/.

mutmut makes every mutant of the two folders (its settings: ``[tool.mutmut]`` in
pyproject.toml); running all of them against the fast unit suite takes hours on two cores, so
this runs a seeded random sample, stratified by module (each module contributes in
proportion to its mutants), and reports the share killed with a 95 % Wilson interval, per
module and in all, and every surviving mutant with its diff. ``--all`` runs every mutant.

    python tests/mutation_sample.py --sample 600 --seed 0 --out results/mutation

writes ``results/mutation/score.json`` and ``results/mutation/survivors.md``. A timeout or
a crash of the tests counts as killed (the suite notices the mutant).

A run stopped before every sampled mutant was checked writes nothing. ``--partial
--report-only`` then reports the checked part of the same sample without running anything,
into ``partial.json`` and ``partial_survivors.md`` (never the final names): mutmut checks
the mutants it expects to be fastest first, so the unchecked rest are those whose covering
tests take longest, and the partial score is not the sample's.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import subprocess
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

MUTMUT = [sys.executable, "-m", "mutmut"]
DETECTED = {"killed", "timeout", "segfault"}
LINE = re.compile(r"^\s*(\S+): (.+)$")


def _statuses() -> dict[str, str]:
    out = subprocess.run(
        MUTMUT + ["results", "--all", "true"], capture_output=True, text=True, check=True
    ).stdout
    found = {}
    for line in out.splitlines():
        m = LINE.match(line)
        if m:
            found[m.group(1)] = m.group(2).strip()
    return found


def _module(name: str) -> str:
    return ".".join(name.split(".")[:2])


def _wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (centre - half, centre + half)


def _sample(names: list[str], size: int, seed: int) -> list[str]:
    by_module = defaultdict(list)
    for name in sorted(names):
        by_module[_module(name)].append(name)
    rng = random.Random(seed)
    chosen = []
    for _, group in sorted(by_module.items()):
        k = max(1, round(size * len(group) / len(names)))
        chosen += rng.sample(group, min(k, len(group)))
    return chosen


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.tmp-")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sample", type=int, default=600, help="mutants to run")
    parser.add_argument("--seed", type=int, default=0, help="the sample's seed")
    parser.add_argument("--all", action="store_true", help="run every mutant (hours)")
    parser.add_argument("--out", default="results/mutation", help="folder for the report")
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: report the sample's statuses as mutmut has them",
    )
    parser.add_argument(
        "--partial",
        action="store_true",
        help="report the checked part of the sample (partial.json)",
    )
    args = parser.parse_args()

    if not args.report_only:
        # mutmut makes the mutants on its first run; a filter that matches nothing stops it
        subprocess.run(MUTMUT + ["run", "so3loco.none"], capture_output=True, text=True)
    every = _statuses()
    if not every:
        print("mutmut made no mutants", file=sys.stderr)
        return 1
    chosen = sorted(every) if args.all else _sample(list(every), args.sample, args.seed)
    if not args.report_only:
        print(f"{len(every)} mutants; running {len(chosen)} (seed {args.seed})", flush=True)
        subprocess.run(MUTMUT + ["run", *chosen], check=False)
    status = _statuses()
    ran = {name: status.get(name, "not checked") for name in chosen}
    unchecked = sorted(n for n, s in ran.items() if s == "not checked")
    if unchecked and not args.partial:
        print(f"{len(unchecked)} sampled mutants were not checked", file=sys.stderr)
        return 1
    planned = len(chosen)
    chosen = [n for n in chosen if ran[n] != "not checked"]
    ran = {n: ran[n] for n in chosen}

    def score(names):
        k = sum(ran[n] in DETECTED for n in names)
        low, high = _wilson(k, len(names))
        return {"mutants": len(names), "killed": k, "score": k / len(names), "ci95": [low, high]}

    modules = defaultdict(list)
    for name in chosen:
        modules[_module(name)].append(name)
    survivors = sorted(n for n, s in ran.items() if s not in DETECTED)
    report = {
        "mutants_made": len(every),
        "sample": len(chosen),
        "planned_sample": planned,
        "unchecked": unchecked,
        "seed": None if args.all else args.seed,
        "statuses": dict(Counter(ran.values())),
        "all": score(chosen),
        "by_module": {m: score(names) for m, names in sorted(modules.items())},
        "survivors": survivors,
    }
    out = Path(args.out)
    name = "partial" if unchecked else "score"
    _write_atomic(out / f"{name}.json", json.dumps(report, indent=2) + "\n")
    part = f" (a partial run: {len(unchecked)} of the {planned} not checked)" if unchecked else ""
    lines = [
        "# Surviving mutants",
        "",
        f"{len(survivors)} of {len(chosen)} sampled mutants survived{part} "
        f"(`python tests/mutation_sample.py --sample {args.sample} --seed {args.seed}`).",
        "",
    ]
    for name in survivors:
        diff = subprocess.run(MUTMUT + ["show", name], capture_output=True, text=True).stdout
        lines += [f"## {name} ({ran[name]})", "", "```diff", diff.strip(), "```", ""]
    _write_atomic(out / ("partial_survivors.md" if unchecked else "survivors.md"), "\n".join(lines))
    a = report["all"]
    print(
        f"killed {a['killed']} / {a['mutants']} = {100 * a['score']:.1f} % "
        f"(95 % CI {100 * a['ci95'][0]:.1f}–{100 * a['ci95'][1]:.1f} %); wrote {out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
