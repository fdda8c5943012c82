"""The result tables in the README and the docs are the ones their JSON files make."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tools.tables import DOCUMENTS, TABLES, fill, render, report_tables, why_so3

ROOT = Path(__file__).resolve().parent.parent


def test_every_marked_table_in_the_repository_is_the_one_its_json_makes():
    assert report_tables(ROOT, check=True) == []
    marked = [
        line
        for doc in DOCUMENTS
        for line in (ROOT / doc).read_text().split("\n")
        if line.startswith("<!-- table: ")
    ]
    assert {m.split()[2] for m in marked} == set(TABLES)  # every table is shown somewhere


def _tree(tmp_path, table_lines):
    (tmp_path / "results").mkdir()
    (tmp_path / "docs").mkdir()
    result = {
        "rows": [
            {"task": "backflip_push", "variant": "nmpc", "falls": 0, "episodes": 10},
            {"task": "backflip_push", "variant": "convex_mpc_world", "falls": 10, "episodes": 10},
        ]
    }
    (tmp_path / "results" / "controllers.json").write_text(json.dumps(result))
    text = "intro\n\n<!-- table: why_so3 -->\n" + "\n".join(table_lines) + "\n\nafter\n"
    for doc in DOCUMENTS:
        (tmp_path / doc).write_text(text if doc == "README.md" else "no tables\n")
    return result


def test_a_stale_table_is_named_rewritten_from_its_json_and_the_rest_kept(tmp_path):
    result = _tree(tmp_path, ["| old | table |", "|---|---|", "| 1 | 2 |"])
    assert report_tables(tmp_path, check=True) == ["README.md: why_so3"]
    assert "| old | table |" in (tmp_path / "README.md").read_text()  # --check changes nothing
    assert report_tables(tmp_path) == ["README.md: why_so3"]
    text = (tmp_path / "README.md").read_text()
    assert text == "intro\n\n<!-- table: why_so3 -->\n" + why_so3(result) + "\n\nafter\n"
    assert "| back-flip (QuadrupedBackflipSRB-v0), pushes 0–60 N | 0/10 | 10/10 | — | — |" in text
    assert report_tables(tmp_path, check=True) == []
    assert not list(tmp_path.glob(".*.tmp-*"))  # atomic_write's staging files


def test_an_unknown_table_or_a_missing_json_is_refused_naming_it(tmp_path):
    with pytest.raises(ValueError, match="unknown table 'nope'; valid tables"):
        fill("<!-- table: nope -->\n| a |\n", tmp_path)
    with pytest.raises(ValueError, match="table 'terrain': .*terrain.json' does not exist"):
        fill("<!-- table: terrain -->\n", tmp_path)


def test_a_table_of_several_files_gets_them_in_order_and_names_the_missing_one(tmp_path):
    def run(env_id, p50):
        row = {"p50_ms": p50, "p90_ms": 2 * p50, "p99_ms": 3 * p50, "iterations_mean": 2.0}
        return {"env_id": env_id, "robot": "r", "gait": "trot", "results": [row]}

    (tmp_path / "bench_nmpc_Go1-v0.json").write_text(json.dumps(run("so3loco/Go1-v0", 0.5)))
    with pytest.raises(ValueError, match="table 'nmpc_loops': .*Quadruped-v0.json' does not"):
        render("nmpc_loops", tmp_path)
    (tmp_path / "bench_nmpc_Quadruped-v0.json").write_text(json.dumps(run("Quadruped-v0", 0.1)))
    rows = render("nmpc_loops", tmp_path).split("\n")[2:]
    assert rows == [
        "| Go1-v0 (r, trot) | 0.50 | 1.00 | 1.50 | 2.00 |",
        "| Quadruped-v0 (r, trot) | 0.10 | 0.20 | 0.30 | 2.00 |",
    ]


def test_report_tables_check_exits_1_naming_the_stale_table(tmp_path):
    _tree(tmp_path, ["| stale |"])
    script = Path(__file__).resolve().parent.parent / "tools" / "report_tables.py"
    run = [sys.executable, str(script), "--root", str(tmp_path)]
    checked = subprocess.run([*run, "--check"], capture_output=True, text=True)
    assert checked.returncode == 1 and "stale table: README.md: why_so3" in checked.stderr
    assert subprocess.run(run, capture_output=True, text=True).returncode == 0
    assert subprocess.run([*run, "--check"], capture_output=True, text=True).returncode == 0


def test_a_learning_table_is_of_one_setting_and_its_rows_follow_the_files():
    """The README's learning tables are filled from the eval files; the expert's row comes
    first, and evaluations of another setting are refused, not mixed into one table."""
    runs = [
        json.loads((ROOT / "results" / "learning" / f"{e}_eval.json").read_text())
        for e in ("residual", "residual_sac", "residual_go1")
    ]
    from so3loco.train.report import learning_table

    rows = learning_table(runs[:2]).split("\n")
    assert rows[2].startswith("| NMPC alone |") and len(rows) == 5
    assert "`residual_ppo`" in rows[3] and "`residual_sac`" in rows[4]
    with pytest.raises(ValueError, match="one setting"):
        learning_table(runs)
