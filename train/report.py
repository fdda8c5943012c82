"""The README's learning tables from ``so3loco eval --json`` files (``so3loco report-learning``).

Evaluations of the same env, command and model mismatch on the same seeds share one table:
the NMPC expert's row first (the evaluation ran it on those seeds), then one row per policy,
with its return as a fraction of the expert's, the change of velocity RMSE against the
expert's, and its training budget. Mean speed is the distance made good over the episode's
nominal length: a policy that stands still does not fall, and this column shows it.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["learning_table", "learning_tables", "comparison_plot"]

_HEADER = (
    "| policy | mean return | falls | mean speed (m/s) | RMSE v (m/s) | RMSE R (rad) | "
    "RMSE p (m) | time per action | vs NMPC: return, RMSE v | training |\n"
    "|---|---|---|---|---|---|---|---|---|---|\n"
)


def _setting(r: dict) -> tuple:
    c = r["command"]
    return (
        r["policy"]["env_id"],
        c["gait"],
        c["speed"],
        c["push"],
        c["seconds"],
        json.dumps(r["env_kwargs"], sort_keys=True),
        tuple(r["seeds"]),
    )


def _grouped(paths: list[str | Path]) -> list[list[dict]]:
    """The eval results of ``paths`` grouped by setting, groups and members in file order."""
    if not paths:
        raise ValueError("need at least one eval JSON file")
    groups: dict[tuple, list[dict]] = {}
    for p in paths:
        r = json.loads(Path(p).read_text())
        if not {"policy", "expert", "command", "mean_speed"} <= r.keys():
            raise ValueError(
                f"{p} is not an `so3loco eval --json` file of this version (needs the keys "
                f"policy, expert, command, mean_speed; has {sorted(r)}): rerun the eval"
            )
        groups.setdefault(_setting(r), []).append(r)
    return list(groups.values())


def _title(r: dict) -> str:
    c = r["command"]
    kw = ", ".join(
        f"`{k}={tuple(v) if isinstance(v, list) else v}`" for k, v in r["env_kwargs"].items()
    )
    seeds = r["seeds"]
    return (
        f"**{r['policy']['env_id'].split('/')[-1]}**, {c['gait']} {c['speed']} m/s, "
        + (f"pushes 0–{c['push']:g} N, " if c["push"] else "no pushes, ")
        + f"{c['seconds']:g} s episodes"
        f"{', mismatch ' + kw if kw else ', no mismatch'}; seeds {seeds[0]}–{seeds[-1]}"
    )


def _row(name: str, m: dict, n: int, speed: float, extra: str, training: str) -> str:
    return (
        f"| {name} | {m['mean_return']:.1f} | {m['falls']}/{n} | {speed:.2f} | "
        f"{m['rmse_velocity']:.3f} | "
        f"{m['rmse_orientation']:.3f} | {m['rmse_position']:.3f} | "
        f"{1e3 * m['ms_per_action']:.1f} µs | {extra} | {training} |\n"
    )


def _training(t: dict | None) -> str:
    if not t:
        return "—"
    if "timesteps" in t:
        return f"{t['timesteps'] / 1e3:.0f}k steps, {t['wall_s'] / 60:.0f} min"
    return f"{t['algo']}: {t['samples']} labels, {t['wall_s']:.0f} s"


def _name(r: dict) -> str:
    path = Path(r["policy"]["policy"])
    # a student file is named by its folder, a residual run by its own (which may hold dots)
    return f"{r['policy']['kind']} `{path.parent.name if path.suffix == '.zip' else path.name}`"


def learning_table(runs: list[dict]) -> str:
    """Markdown: the table of eval results ``runs`` of one setting (the expert's row, then
    one per policy, in order), without its title."""
    first = runs[0]
    if any(_setting(r) != _setting(first) for r in runs[1:]):
        raise ValueError(
            "one learning table needs eval results of one setting (env, command, mismatch, "
            f"seeds); these are of {len({_setting(r) for r in runs})}"
        )
    n = len(first["seeds"])
    text = _HEADER + _row("NMPC alone", first["expert"], n, first["mean_speed"]["expert"], "—", "—")
    for r in runs:
        m, e = r["policy"], r["expert"]
        dv = m["rmse_velocity"] / e["rmse_velocity"] - 1.0
        f = r["return_fraction"]
        ret = f"{100 * f:.1f} %" if f < 2 else f"×{f:.1f}"
        extra = f"{ret}, {100 * dv:+.0f} %"
        speed = r["mean_speed"]["policy"]
        text += _row(_name(r), m, n, speed, extra, _training(r.get("training")))
    return text.rstrip("\n")


def learning_tables(paths: list[str | Path]) -> str:
    """Markdown: one table per setting (module docstring), each under its title, in the order
    the files come."""
    return "\n".join(
        _title(runs[0]) + "\n\n" + learning_table(runs) + "\n" for runs in _grouped(paths)
    )


def _short_setting(r: dict) -> str:
    kw = ", ".join(
        f"{k.replace('_scale', '').replace('_steps', '')} {v[0] if isinstance(v, list) else v:g}"
        for k, v in r["env_kwargs"].items()
    )
    return f"{r['policy']['env_id'].split('/')[-1]} ({kw or 'nominal'})"


def comparison_plot(paths: list[str | Path], out: str | Path) -> Path:
    """Bars of fall rate, mean speed, velocity RMSE and return per policy, the NMPC's beside.

    One bar group per setting (as in :func:`learning_tables`), written atomically as a PNG.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import atomic_write

    labels, rows = [], []
    for runs in _grouped(paths):
        setting = _short_setting(runs[0])
        labels.append(f"{setting}: NMPC alone")
        first = runs[0]
        rows.append((first["expert"], len(first["seeds"]), first["mean_speed"]["expert"], "0.5"))
        for r in runs:
            labels.append(f"{setting}: {_name(r).replace('`', '')}")
            rows.append((r["policy"], len(r["seeds"]), r["mean_speed"]["policy"], "C0"))
    fig, axes = plt.subplots(
        1, 4, figsize=(18, 0.42 * len(rows) + 1.2), sharey=True, constrained_layout=True
    )
    y = list(range(len(rows)))[::-1]
    metrics = [
        ("fall rate", lambda m, n, v: m["falls"] / n),
        ("mean speed (m/s)", lambda m, n, v: v),
        ("velocity RMSE (m/s)", lambda m, n, v: m["rmse_velocity"]),
        ("mean return", lambda m, n, v: m["mean_return"]),
    ]
    for ax, (title, value) in zip(axes, metrics, strict=True):
        ax.barh(y, [value(m, n, v) for m, n, v, _ in rows], color=[c for *_, c in rows])
        ax.set_title(title)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, labels, fontsize=8)
    return atomic_write(Path(out), lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
