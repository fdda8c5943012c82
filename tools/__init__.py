"""Repository tooling: what rewrites this repository's README, docs and result tables.

Not part of the installed package (``setup.py`` packages the four folders only): it is run
from a checkout, ``python tools/report_tables.py``, by the Makefile's ``results-*`` targets.
"""
