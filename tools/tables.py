"""The result tables of the README and the docs, made from the JSON files that hold them
(``python tools/report_tables.py``: repository tooling, not installed with the package).

A table in a markdown file is generated where a marker line names it,

    <!-- table: NAME -->

and the table's rows follow the marker (every line up to the first that does not start with
``|``). :func:`fill` rewrites each such block from :data:`TABLES` ``[NAME]``: the JSON file
(under the results folder) and the function that formats it, the same functions the benches
print their tables with. The ``make results-*`` targets end with ``make report-tables``;
``python tools/report_tables.py --check`` fails, naming the tables, where a file holds a table its
JSON does not make (a test runs it on the repository's files).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

from so3loco.train.bench import env_table, format_compiled, loops_table, nmpc_table, threads_table
from so3loco.train.bench_controllers import format_controllers
from so3loco.train.bench_ray import ray_table
from so3loco.train.bench_robots import format_robots, robots_headline
from so3loco.train.bench_terrain import format_terrain
from so3loco.train.bench_vec import vec_table
from so3loco.train.gaits_report import format_gaits
from so3loco.train.io import atomic_write
from so3loco.train.report import learning_table
from so3loco.train.weights import weights_table

__all__ = [
    "TABLES",
    "DOCUMENTS",
    "fill",
    "render",
    "report_tables",
    "why_so3",
    "mutation_table",
    "foothold_table",
]

_MARKER = re.compile(r"^<!-- table: ([a-z0-9_]+) -->$")

_HEADLINE_TASKS = {
    "backflip_push": "back-flip (QuadrupedBackflipSRB-v0), pushes 0–60 N",
    "backflip_articulated": "articulated back-flip (QuadrupedBackflip-v0)",
    "floor_to_wall": "floor to wall (QuadrupedFloorToWallSRB-v0)",
    "side_back_flip": "side flip then back-flip (QuadrupedSideBackFlipSRB-v0)",
}
_HEADLINE_VARIANTS = ("nmpc", "convex_mpc_world", "convex_mpc_pitch_first", "convex_mpc_roll_first")


def why_so3(result: dict) -> str:
    """The README's headline of ``bench controllers``: falls per controller on the maneuvers
    (— where a chart does not run on a task)."""
    rows = {(r["task"], r["variant"]): r for r in result["rows"]}
    lines = [
        "| task | NMPC | world ZYX | pitch-first | roll-first |",
        "|---|---|---|---|---|",
    ]
    for task, label in _HEADLINE_TASKS.items():
        cells = []
        for v in _HEADLINE_VARIANTS:
            r = rows.get((task, v))
            cells.append("—" if r is None else f"{r['falls']}/{r['episodes']}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def foothold_table(runs: list[dict]) -> str:
    """The articulated section's table of ``foothold_hip``: rollout metrics in pairs, the
    ``"commanded"`` then the ``"measured"`` run of one env and command."""
    lines = [
        "| env | command | `commanded`: made / commanded (m/s), RMSE R "
        "| `measured` (their default): made / commanded (m/s), RMSE R |",
        "|---|---|---|---|",
    ]
    for commanded, measured in zip(runs[::2], runs[1::2], strict=True):
        if (commanded["foothold_hip"], measured["foothold_hip"]) != ("commanded", "measured"):
            raise ValueError("foothold_table needs each env's commanded run, then its measured")
        cells = [
            f"{r['mean_speed'] / r['speed']:+.2f} ({r['mean_speed']:+.3f}), "
            f"{r['rmse_orientation']:.3f} rad"
            for r in (commanded, measured)
        ]
        lines.append(
            f"| {commanded['env_id'].split('/')[-1]} | {commanded['speed']:g} m/s | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines)


def mutation_table(score: dict) -> str:
    """``make mutation``'s score per module (``results/mutation/score.json``), then in all."""
    lines = ["| module | killed | score |", "|---|---|---|"]
    rows = [*score["by_module"].items(), ("all", score["all"])]
    for module, s in rows:
        name = "**all**" if module == "all" else f"`{module}`"
        lines.append(f"| {name} | {s['killed']} / {s['mutants']} | {100 * s['score']:.0f} % |")
    return "\n".join(lines)


_LEARNING = {  # learning table name -> its `so3loco eval --json` files, rows in this order
    "learning_students": ("dagger", "bc"),
    "learning_student_go1": ("student_go1", "student_go1_s1", "student_go1_s2", "student_go1_onnx"),
    "learning_student_go2": ("student_go2",),
    "learning_student_go1_mixed": ("student_go1_mixed",),
    "learning_student_spot_mixed": ("student_spot_mixed",),
    "learning_student_spot": (
        "student_spot",
        "student_spot_s1",
        "student_spot_s2",
        "student_spot_onnx",
    ),
    "learning_quadruped": ("residual", "residual_sac", "scratch"),
    "learning_go1": ("residual_go1",),
    "learning_srb": ("residual_srb",),
    "learning_srb_heavy": (
        "residual_srb_heavy",
        "residual_sac_srb_heavy",
        "scratch_srb_heavy",
        "residual_srb_heavy16",
        "residual_srb_heavy_seed1",
        "residual_srb_heavy16_seed1",
        "residual_srb_heavy_seed2",
        "residual_srb_heavy16_seed2",
    ),
}
_FOOTHOLD_RUNS = tuple(
    f"foothold_hip/{env}_{hip}/metrics.json"
    for env in ("Monopod-v0", "Biped-v0")
    for hip in ("commanded", "measured")
)

TABLES: dict[str, tuple[str | tuple[str, ...], Callable]] = {
    "why_so3": ("controllers.json", why_so3),
    "controllers": ("controllers.json", format_controllers),
    "terrain": ("terrain.json", format_terrain),
    "robots": ("robots.json", format_robots),
    "robots_headline": ("robots.json", robots_headline),
    "srb_gaits": ("srb_gaits.json", format_gaits),
    "articulated_gaits": ("articulated_gaits.json", format_gaits),
    "compiled": ("bench_compiled.json", format_compiled),
    "vec_srb": ("bench_vec.json", vec_table),
    "vec_quadruped": ("bench_vec_quadruped.json", vec_table),
    "weights": ("weights.json", weights_table),
    "nmpc_solve": ("bench_nmpc.json", nmpc_table),
    "nmpc_loops": (("bench_nmpc_Go1-v0.json", "bench_nmpc_Quadruped-v0.json"), loops_table),
    "mutation": ("mutation/score.json", mutation_table),
    "ray": ("ray.json", ray_table),
    "threads": (("bench_threads.json", "bench_threads_pinned.json"), threads_table),
    "env_quadruped": ("bench_env_quadruped.json", env_table),
    "foothold_hip": (_FOOTHOLD_RUNS, foothold_table),
    "terrain_dagger": (("terrain_dagger.json",), learning_table),
    "terrain_rl": (("terrain_rl.json", "terrain_pd.json"), learning_table),
    **{
        name: (tuple(f"learning/{e}_eval.json" for e in evals), learning_table)
        for name, evals in _LEARNING.items()
    },
}
"""Table name -> (its JSON file under the results folder, or a tuple of them whose contents
the function gets as a list, and the function that formats it)."""

DOCUMENTS = (
    "README.md",
    "results/README.md",
    "docs/environments.md",
    "docs/testing.md",
    "docs/command_line.md",
)
"""The files, relative to the repository's root, whose marked tables are generated."""


def render(name: str, results: Path) -> str:
    """The table ``name`` from its JSON file under ``results``."""
    if name not in TABLES:
        raise ValueError(f"unknown table {name!r}; valid tables: {sorted(TABLES)}")
    source, fmt = TABLES[name]
    files = source if isinstance(source, tuple) else (source,)
    data = []
    for file in files:
        path = Path(results) / file
        try:
            data.append(json.loads(path.read_text()))
        except FileNotFoundError:
            raise ValueError(f"table {name!r}: {str(path)!r} does not exist") from None
    return fmt(data if isinstance(source, tuple) else data[0])


def fill(text: str, results: Path) -> tuple[str, list[str]]:
    """``text`` with every marked table made afresh (module docstring), and the names of the
    tables that changed."""
    lines = text.split("\n")
    out, changed, i = [], [], 0
    while i < len(lines):
        out.append(lines[i])
        match = _MARKER.match(lines[i])
        i += 1
        if match is None:
            continue
        j = i
        while j < len(lines) and lines[j].startswith("|"):
            j += 1
        table = render(match.group(1), results).split("\n")
        if table != lines[i:j]:
            changed.append(match.group(1))
        out.extend(table)
        i = j
    return "\n".join(out), changed


def report_tables(root: Path, check: bool = False) -> list[str]:
    """Fill the marked tables of :data:`DOCUMENTS` under ``root`` from ``root/results``;
    with ``check`` only say which differ. Returns ``"file: table"`` for each that changed
    (or, with ``check``, would)."""
    root = Path(root)
    stale = []
    for doc in DOCUMENTS:
        path = root / doc
        text = path.read_text()
        new, changed = fill(text, root / "results")
        stale += [f"{doc}: {name}" for name in changed]
        if changed and not check:
            atomic_write(path, lambda tmp, new=new: Path(tmp).write_text(new))
    return stale
