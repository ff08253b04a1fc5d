"""The scripts in examples/: each runs as a user runs it (its own process, --quick) and writes
the figure it announces.

The scripts import the installed planner (a script's folder, not the checkout, is first on
its sys.path), so these tests hold for a non-editable install too, run from a checkout.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PNG = b"\x89PNG\r\n\x1a\n"

#: Each script and the files it writes into -o (figures first).
WRITES = {
    "simulate_card.py": ["card_summary.png"],
    "plan_card_rotation.py": ["plan_rotation.png", "plan_relocation.png"],
    "own_grasp_from_file.py": ["my_grasp_summary.png", "my_grasp.csv", "my_grasp_plan.json"],
    "compare_qp_backends.py": ["qp_backends.png"],
    "replay_in_mujoco.py": ["mujoco_replay.png"],
}
NEEDS_MUJOCO = {"replay_in_mujoco.py"}


def run_example(script: str, out: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``python examples/SCRIPT --quick -o OUT ARGS``, from inside ``out`` (so that nothing
    lands in the checkout even where a script ignored ``--out``)."""
    command = [sys.executable, str(EXAMPLES / script), "--quick", "-o", str(out), *args]
    return subprocess.run(command, cwd=out, capture_output=True, text=True, timeout=300)


def check_outputs(script: str, out: Path, done: subprocess.CompletedProcess[str]) -> None:
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    for name in WRITES[script]:
        path = out / name
        assert path.is_file(), f"{script} did not write {name}: {done.stdout}"
        assert path.stat().st_size > len(PNG)
        if name.endswith(".png"):
            assert path.read_bytes().startswith(PNG), f"{name} is not a PNG"
        assert str(path) in done.stdout, f"{script} does not say it wrote {name}"
    assert sorted(p.name for p in out.iterdir()) == sorted(WRITES[script])


@pytest.mark.parametrize("script", sorted(set(WRITES) - NEEDS_MUJOCO))
def test_example_writes_the_figure_it_announces(script, tmp_path):
    check_outputs(script, tmp_path, run_example(script, tmp_path))


# Its outcome depends on an optional extra; CI runs it again with ".[dev]" (-m extras).
@pytest.mark.extras
def test_mujoco_example_writes_its_replay_figure(tmp_path):
    pytest.importorskip("mujoco", reason='MuJoCo is an optional extra: "planner[mujoco]"')
    script = "replay_in_mujoco.py"
    check_outputs(script, tmp_path, run_example(script, tmp_path))


def test_mujoco_example_without_mujoco_says_how_to_install_it(tmp_path):
    # A sitecustomize that hides MuJoCo, as on an install without the extra.
    (tmp_path / "sitecustomize.py").write_text("import sys\nsys.modules['mujoco'] = None\n")
    out = tmp_path / "out"
    out.mkdir()
    path = os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))
    command = [sys.executable, str(EXAMPLES / "replay_in_mujoco.py"), "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": path}
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 1
    assert 'pip install "planner[mujoco]"' in done.stderr
    assert "Traceback" not in done.stderr
    assert not any(out.iterdir())


def test_every_example_is_tested_and_listed_in_its_readme():
    scripts = {p.name for p in EXAMPLES.glob("*.py")}
    assert scripts == set(WRITES)
    readme = (EXAMPLES / "README.md").read_text(encoding="utf-8")
    for script in scripts:
        assert f"examples/{script}" in readme


def test_own_grasp_example_takes_another_grasp_file(tmp_path):
    grasp = Path(__file__).resolve().parent.parent / "problems" / "pentagon_on_table.toml"
    done = run_example("own_grasp_from_file.py", tmp_path, str(grasp))
    check_outputs("own_grasp_from_file.py", tmp_path, done)
    assert "pentagon on a table" in done.stdout
