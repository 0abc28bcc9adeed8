"""The example scripts run and write what they say."""

import subprocess
import sys


def test_control_map_example_draws_both_figures(repo, tmp_path):
    p = subprocess.run(
        [sys.executable, str(repo / "python" / "examples" / "control_map.py"), "--out", str(tmp_path), "--starts", "3"],
        capture_output=True, text=True,
    )
    assert p.returncode == 0, p.stderr
    for ext in ("png", "svg"):
        assert (tmp_path / f"control_map.{ext}").stat().st_size > 10_000
    table = [line for line in p.stdout.splitlines() if line.startswith("| ") and "start" not in line]
    assert len(table) == 3, p.stdout


def test_bench_prints_both_timings_and_their_ratio(repo):
    p = subprocess.run(
        [sys.executable, str(repo / "python" / "examples" / "bench_control.py"), "--count", "1000", "--rounds", "3"],
        capture_output=True, text=True,
    )
    assert p.returncode == 0, p.stderr
    assert "Rust" in p.stdout and "Python" in p.stdout and "ratio Python / Rust" in p.stdout


def test_compare_with_cli_finds_the_same_numbers(repo):
    p = subprocess.run(
        [sys.executable, str(repo / "python" / "examples" / "compare_with_cli.py"), "--seed", "4", "--count", "5"],
        capture_output=True, text=True,
    )
    assert p.returncode == 0, p.stderr
    assert "evaluate identical: True; plan identical on 3 states: True" in p.stdout, p.stdout
