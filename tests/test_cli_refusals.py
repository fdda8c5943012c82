"""Bad command lines are one line naming the flag, and leave nothing behind."""

import pytest

from so3loco.train import cli


@pytest.mark.parametrize(
    "argv, said",
    [
        (["rollout", "QuadrupedSRB-v0", "--out", ""], "--out: expected a folder or file name"),
        (
            ["train", "dagger", "QuadrupedSRB-v0", "--net-arch", "100000000,100000000"],
            "--net-arch: expected layer sizes like 64,64 (integers 1..4096)",
        ),
        (["bench", "gaits", "--speeds", "0,0.5"], "--speeds: each fraction must be in (0, 1]"),
        (["plot-learning", "--out", ""], "--out: expected a folder or file name"),
    ],
)
def test_a_bad_flag_is_argparses_one_line_naming_it(argv, said, capsys):
    with pytest.raises(SystemExit) as refused:
        cli.main(argv)
    assert refused.value.code == 2
    assert said in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, said",
    [
        (["sweep", "QuadrupedSRB-v0", "--seeds", "-1"], "--seeds must be comma-separated integers"),
        (["sweep", "QuadrupedSRB-v0", "--residual-scales", "-1"], "--residual-scales must be"),
        (["sweep", "QuadrupedSRB-v0", "--mass-scales", "0"], "--mass-scales must be"),
        (
            ["bench", "vec", "QuadrupedSRB-v0", "--num-envs", "1", "--workers", "2"],
            "a worker needs an env of its own",
        ),
        (["plot-learning"], "plot-learning needs runs to plot"),
    ],
)
def test_a_bad_combination_is_one_line_and_nothing_is_written(
    argv, said, capsys, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0]
    assert list(tmp_path.iterdir()) == []
