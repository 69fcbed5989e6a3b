"""The PPO chapter's shipped ablations (rlcourse/data/ppo_*_ablation.json): what they hold, and a slow rerun of
part of each by the command the chapter shows, compared with the file.

pytest does not collect benchmarks/, so the script is loaded from its file, and run as a user runs it for its bad
input.
"""

import importlib.util
import pathlib
import subprocess
import sys
from importlib.resources import files

import pytest

from rlcourse.sweep import load_sweep

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "ppo_ablations.py"
SHIPPED = {study: pathlib.Path(files("rlcourse") / "data" / f"ppo_{study}_ablation.json")
           for study in ("cartpole", "pendulum")}


def load_script():
    spec = importlib.util.spec_from_file_location("ppo_ablations", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("study", sorted(SHIPPED))
def test_a_shipped_ablation_holds_every_variant_on_every_seed_with_its_evaluations(study):
    env_id, seeds, settings, variants = load_script().STUDIES[study]
    shipped = load_sweep(SHIPPED[study])
    fixed = {key: values[0] for key, values in settings.items()}
    assert sorted((r["name"], r["seed"]) for r in shipped.records) == sorted(
        (name, seed) for name in variants for seed in seeds)
    for r in shipped.records:
        assert (r["env"], r["algo"], r["status"]) == (env_id, "ppo", "ok")
        assert r["setting"] == {k: str(v) for k, v in {**fixed, **variants[r["name"]]}.items()}  # records: text
        evaluations = shipped.curve(r, "evaluations.csv")
        assert len(evaluations["env_steps"]) >= 1 and evaluations["env_steps"][-1] == r["env_steps"]
        assert evaluations["mean"][-1] == pytest.approx(r["final_eval_mean"])


def test_the_script_refuses_an_unknown_variant_in_one_line(tmp_path):
    out = subprocess.run([sys.executable, str(SCRIPT), "--study", "cartpole", "--variants", "no PPO",
                          "--out", str(tmp_path / "x.json")], capture_output=True, text=True)
    assert out.returncode == 2 and "unknown variant 'no PPO'" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "x.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize("study, variant", [("cartpole", "all details (default)"), ("pendulum", "the preset")])
def test_a_shipped_ablation_is_what_the_command_makes(tmp_path, study, variant):
    """The chapter's command for one run of each study (each run is seeded by its seed alone, so this reruns one of
    the shipped runs). Bit-equal on the machine that made the file; elsewhere floating point may part the runs,
    so what is compared is what the chapter claims: solved or not alike, within two evaluations of each other,
    and final returns of the same size."""
    out = tmp_path / "again.json"
    subprocess.run([sys.executable, str(SCRIPT), "--study", study, "--seeds", "0", "--variants", variant,
                    "--workers", "1", "--out", str(out)], check=True, capture_output=True)
    [new] = load_sweep(out).records
    [old] = [r for r in load_sweep(SHIPPED[study]).records if (r["name"], r["seed"]) == (variant, 0)]
    assert new["setting"] == old["setting"] and bool(new["solved"]) == bool(old["solved"])
    grid = load_sweep(SHIPPED[study]).curve(old, "evaluations.csv")["env_steps"]
    step = grid[1] - grid[0] if len(grid) > 1 else grid[0]
    assert abs(new["env_steps"] - old["env_steps"]) <= 2 * step
    assert abs(new["final_eval_mean"] - old["final_eval_mean"]) < max(100.0, 0.25 * abs(old["final_eval_mean"]))
