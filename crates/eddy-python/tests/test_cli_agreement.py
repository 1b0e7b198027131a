"""Python and the CLI are one simulator: the same scene gives byte-identical final positions,
the same error messages, and each resumes the other's checkpoints."""

import json
import subprocess

import numpy as np
import pytest

import eddy


def read_ply(path):
    """The fluid's positions and velocities from a binary PLY frame of eddy (float32 x y z
    vx vy vz density pressure per vertex, in id order)."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode()
    count = int(next(line.split()[2] for line in header.splitlines() if line.startswith("element vertex")))
    properties = [line.split()[2] for line in header.splitlines() if line.startswith("property")]
    rows = np.frombuffer(data[end:], dtype="<f4").reshape(count, len(properties))
    return rows, properties


def cli_run(eddy_bin, out, preset, sets):
    command = [eddy_bin, "run", "--preset", preset, "--out", str(out), "--quiet"]
    for key, value in sets.items():
        command += ["--set", f"{key}={value}"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("method", ["muller2003", "dfsph"])
def test_the_same_scene_gives_byte_identical_final_positions(eddy_bin, tmp_path, method):
    sets = {
        "particles.count": 1500,
        "duration": 0.15,
        "solver.method": method,
        "output.formats": "['ply']",
        "output.every": 0.15,
        "output.video": "false",
    }
    summary = cli_run(eddy_bin, tmp_path, "dam-break-2d", sets)
    rows, properties = read_ply(tmp_path / "final.ply")
    assert properties[:2] == ["x", "y"]
    sim = eddy.Simulation.preset(
        "dam-break-2d", {"particles.count": 1500, "duration": 0.15, "solver.method": method}
    )
    sim.run()
    assert sim.steps == summary["steps"]
    assert sim.time == summary["simulated_time"]
    cli_positions = np.ascontiguousarray(rows[:, :2])
    assert cli_positions.tobytes() == sim.positions.tobytes()
    assert np.ascontiguousarray(rows[:, 3:5]).tobytes() == sim.velocities.tobytes()


def test_the_error_messages_are_the_clis(eddy_bin):
    result = subprocess.run(
        [eddy_bin, "run", "--preset", "dam-break-2d", "--set", "solver.viscosity=-1"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    with pytest.raises(eddy.SceneError) as caught:
        eddy.Simulation.preset("dam-break-2d", {"solver.viscosity": -1})
    assert str(caught.value) in result.stderr


def test_python_resumes_a_cli_run_and_continues_it_bit_identically(eddy_bin, tmp_path):
    base = {"particles.count": 800, "output.formats": "['ply']", "output.video": "false"}
    cli_run(eddy_bin, tmp_path / "short", "dam-break-2d", {**base, "duration": 0.08, "output.every": 0.08})
    cli_run(eddy_bin, tmp_path / "long", "dam-break-2d", {**base, "duration": 0.16, "output.every": 0.16})
    sim = eddy.Simulation.resume(tmp_path / "short")
    assert sim.time >= 0.08
    sim.run(until=0.16)
    rows, _ = read_ply(tmp_path / "long" / "final.ply")
    assert np.ascontiguousarray(rows[:, :2]).tobytes() == sim.positions.tobytes()


def test_the_cli_resumes_a_python_checkpoint_folder(eddy_bin, tmp_path):
    """A Python checkpoint in a run folder (beside scene.toml) is one `eddy resume` reads."""
    sets = {"particles.count": 800, "duration": 0.1, "output.formats": ["ply"], "output.video": False}
    sim = eddy.Simulation.preset("dam-break-2d", sets)
    sim.run(until=0.05)
    folder = tmp_path / "run"
    (folder / "frames").mkdir(parents=True)
    (folder / "scene.toml").write_text(sim.scene)
    sim.checkpoint(folder / "checkpoint.bin")
    subprocess.run([eddy_bin, "resume", str(folder), "--quiet"], check=True, capture_output=True, text=True)
    sim.run(until=0.1)
    rows, _ = read_ply(folder / "final.ply")
    assert np.ascontiguousarray(rows[:, :2]).tobytes() == sim.positions.tobytes()
