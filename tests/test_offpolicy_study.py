"""The off-policy chapter's shipped study (rlcourse/data/offpolicy_pendulum.csv): what it holds, and a slow rerun of
part of it by the command the chapter shows, compared with the file.

pytest does not collect benchmarks/, so the script is loaded from its file, and run as a user runs it for its bad
input.
"""

import importlib.util
import pathlib
import subprocess
import sys
from importlib.resources import files

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "offpolicy_pendulum.py"
SHIPPED = files("rlcourse") / "data" / "offpolicy_pendulum.csv"


def load_script():
    spec = importlib.util.spec_from_file_location("offpolicy_pendulum", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def by_run(rows):
    runs = {}
    for r in rows:
        runs.setdefault((r["variant"], int(r["seed"])), []).append(r)
    return runs


def test_the_shipped_study_holds_every_variant_on_two_seeds_on_one_grid():
    study = load_script()
    runs = by_run(study.read(SHIPPED))
    assert sorted(runs) == sorted((v, s) for v in study.VARIANTS for s in (0, 1))
    for (variant, _), rows in runs.items():
        steps = [r["env_steps"] for r in rows]
        assert steps == [study.EVAL_EVERY * (i + 1) for i in range(len(steps))], variant
        deterministic = variant.startswith(("DDPG", "TD3"))
        assert all((r["q_policy"] is not None) == deterministic for r in rows), variant
        assert all((r["alpha"] is not None) == variant.startswith("SAC") for r in rows), variant
        if deterministic:  # they train for the whole budget
            assert steps[-1] >= study.TD3_STEPS
    fixed = [r["alpha"] for r in runs[("SAC alpha 1", 0)]]
    assert fixed == [1.0] * len(fixed)


def test_the_script_refuses_an_unknown_variant_in_one_line(tmp_path):
    out = subprocess.run([sys.executable, str(SCRIPT), "--variants", "TD4", "--out", str(tmp_path / "x.csv")],
                         capture_output=True, text=True)
    assert out.returncode != 0 and "unknown variant 'TD4'" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.slow
def test_the_shipped_study_is_what_the_command_makes(tmp_path):
    """The chapter's command for one seed of TD3 and SAC (each run is seeded by its seed alone, so this reruns
    two of the shipped runs), compared evaluation by evaluation. Bit-equal on the machine that made the file;
    elsewhere floating point may part the runs, so what is compared is what the chapter claims: the same grid,
    solved or not alike, within two evaluations of each other, and returns of the same size."""
    out = tmp_path / "again.csv"
    subprocess.run([sys.executable, str(SCRIPT), "--seeds", "0", "--variants", "TD3", "SAC", "--out", str(out)],
                   check=True, capture_output=True)
    study = load_script()
    again, shipped = by_run(study.read(out)), by_run(study.read(SHIPPED))
    for key in again:
        new, old = again[key], shipped[key]
        solve = lambda rows: next((r["env_steps"] for r in rows if r["mean"] >= -200), None)
        assert (solve(new) is None) == (solve(old) is None), key
        if solve(new) is not None:
            assert abs(solve(new) - solve(old)) <= 2 * study.EVAL_EVERY, key
        n = min(len(new), len(old))
        assert [r["env_steps"] for r in new[:n]] == [r["env_steps"] for r in old[:n]]
        assert abs(np.median([r["mean"] for r in new[:n]]) - np.median([r["mean"] for r in old[:n]])) < 300, key
