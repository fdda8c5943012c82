"""``so3loco plot-learning`` and ``report-learning`` (the README's own tables are repository
tooling: ``tools/report_tables.py``)."""

from __future__ import annotations

from pathlib import Path

from ..extras import require_extra
from .flags import out_path


def _report_learning(args) -> int:
    from ..io import atomic_write
    from ..report import comparison_plot, learning_tables

    text = learning_tables(args.evals)
    if args.png:
        print(f"wrote {comparison_plot(args.evals, args.png)}")
    if args.out:
        atomic_write(Path(args.out), lambda tmp: Path(tmp).write_text(text))
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def _plot_learning(args) -> int:
    if not (args.rl or args.dagger):
        raise ValueError("plot-learning needs runs to plot: --rl RUN ... and/or --dagger RUN ...")
    require_extra("train", "so3loco plot-learning (reading tensorboard logs)")
    from ..plots import plot_learning, steps_to_return

    path = plot_learning(args.rl or [], args.dagger or [], args.out)
    print(f"wrote {path}")
    if args.passes is not None:
        for run in args.rl or []:
            step = steps_to_return(run, args.passes)
            print(f"{run}: training return passes {args.passes:g} at step {step}")
    return 0


def add_commands(sub, fmt: dict) -> None:
    """Add this module's commands to the ``so3loco`` parser's subcommands."""
    pl = sub.add_parser("plot-learning", help="learning curves of training runs as a PNG")
    pl.add_argument("--rl", nargs="*", help="run directories of train residual")
    pl.add_argument("--dagger", nargs="*", help="run directories of train dagger")
    pl.add_argument("--out", type=out_path, default="results/learning/curves.png")
    pl.add_argument(
        "--passes", type=float, default=None, help="print the step each RL run's return passes this"
    )
    pl.set_defaults(func=_plot_learning)

    rl = sub.add_parser("report-learning", help="markdown tables from eval --json files")
    rl.add_argument("evals", nargs="+", help="files written by so3loco eval --json")
    rl.add_argument("--out", default=None, help="markdown file (default: print)")
    rl.add_argument("--png", default=None, help="also a bar plot of the comparison")
    rl.set_defaults(func=_report_learning)
