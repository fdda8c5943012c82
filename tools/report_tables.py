"""Fill the README's and the docs' marked result tables from ``results/*.json``.

    python tools/report_tables.py [--root DIR] [--check]

``--check`` changes nothing and exits 1 naming each stale table (a test runs it on the
repository's files). Run from a checkout (the Makefile's ``report-tables``); it is not
installed with the package.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script: the checkout's root holds tools/
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tools.tables import DOCUMENTS, report_tables  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="report_tables", description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=".", help="the repository's root (default: here)")
    parser.add_argument(
        "--check", action="store_true", help="change nothing; exit 1 naming the stale tables"
    )
    args = parser.parse_args(argv)
    root = Path(args.root)
    missing = [d for d in DOCUMENTS if not (root / d).is_file()]
    if missing:
        print(f"report_tables: --root {args.root!r} lacks {missing}", file=sys.stderr)
        return 2
    try:
        stale = report_tables(root, check=args.check)
    except ValueError as e:
        print(f"report_tables: {e}", file=sys.stderr)
        return 2
    if args.check:
        for item in stale:
            print(f"stale table: {item}", file=sys.stderr)
        return 1 if stale else 0
    print("\n".join(f"rewrote {item}" for item in stale) or "every table is current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
