"""Errors as exceptions with their locations, panics caught at the boundary, the GIL released
while stepping, Ctrl-C."""

import _thread
import signal
import threading
import time

import numpy as np
import pytest

import eddy
from conftest import small_dam

BAD_SCENE = """\
dimension = 2
duration = 1.0

[domain]
min = [0.0, 0.0]
max = [2.0, 2.0]

[particles]
count = 300

[[fluid]]
min = [0.0, 0.0]
max = [1.0, 1.0]

[solver]
viscosity = -0.5
"""


def test_a_bad_field_is_located_by_line_column_and_field():
    with pytest.raises(eddy.SceneError) as caught:
        eddy.Simulation.from_toml(BAD_SCENE)
    e = caught.value
    assert isinstance(e, eddy.EddyError) and isinstance(e, ValueError)
    assert e.file == "<string>"
    assert e.field == "solver.viscosity"
    assert (e.line, e.column) == (16, 13)
    assert "-0.5 is not allowed" in e.reason
    assert str(e).startswith("in <string>, line 16, column 13, field `solver.viscosity`")


def test_a_syntax_error_has_a_line_and_no_field():
    with pytest.raises(eddy.SceneError) as caught:
        eddy.Simulation.from_toml("dimension = 2\nduration = = 1\n")
    assert caught.value.line == 2 and caught.value.field is None


def test_an_unknown_override_names_the_override():
    with pytest.raises(eddy.SceneError) as caught:
        eddy.Simulation.preset("dam-break-2d", {"solver.viscosty": 0.01})
    e = caught.value
    assert e.override is not None and "viscosty" in str(e)
    with pytest.raises(eddy.SceneError, match="there is no preset `nope`; the presets are: dam-break-2d"):
        eddy.Simulation.preset("nope")
    with pytest.raises(TypeError, match="overrides are a dict"):
        eddy.Simulation.preset("dam-break-2d", 42)
    with pytest.raises(TypeError, match="not a scene value"):
        eddy.Simulation.preset("dam-break-2d", {"duration": object()})


def test_a_missing_file_is_a_file_error(tmp_path):
    with pytest.raises(eddy.FileError, match="reading the scene file"):
        eddy.Simulation.from_file(tmp_path / "missing.toml")


def test_a_blow_up_is_a_simulation_error_with_step_and_hint():
    sim = eddy.Simulation.preset("seed-exact-2d", {"particles.count": 2000, "solver.viscosity": 0.1})
    with pytest.raises(eddy.SimulationError) as caught:
        sim.run(until=2.0)
    e = caught.value
    assert isinstance(e, RuntimeError)
    assert e.step > 0 and e.step == sim.steps
    assert e.kind in ("non-finite", "cfl-violation", "time-step-too-small")
    assert e.hint and e.hint in str(e)
    assert str(e).startswith(f"step {e.step} (t = ")


def test_a_panic_becomes_an_internal_error_and_python_goes_on():
    for in_worker in (False, True):
        with pytest.raises(eddy.InternalError, match="deliberate panic"):
            eddy._eddy._panic(in_worker)
    # The interpreter and the package still work.
    assert small_dam().step()["step"] == 1


def test_threads_argument():
    assert small_dam().threads >= 1
    assert eddy.Simulation.preset("dam-break-2d", {"particles.count": 300}, threads=1).threads == 1
    with pytest.raises(ValueError, match="threads=0"):
        eddy.Simulation.preset("dam-break-2d", threads=0)


def test_results_do_not_depend_on_the_thread_count():
    one = eddy.Simulation.preset("dam-break-2d", {"particles.count": 800}, threads=1)
    two = eddy.Simulation.preset("dam-break-2d", {"particles.count": 800}, threads=2)
    one.run(until=0.05)
    two.run(until=0.05)
    assert np.array_equal(one.positions, two.positions)


def test_the_gil_is_released_while_stepping():
    """While another thread steps, this one keeps running: a loop of 1 ms sleeps gets its turns
    (with the GIL held through the steps it would wake only between the stretches of steps)."""
    sim = eddy.Simulation.preset("dam-break-2d", {"particles.count": 20000}, threads=1)
    done = threading.Event()

    def work():
        for _ in range(60):
            sim.step()
        done.set()

    worker = threading.Thread(target=work)
    start = time.perf_counter()
    worker.start()
    turns = 0
    while not done.is_set():
        time.sleep(0.001)
        turns += 1
    worker.join()
    elapsed = time.perf_counter() - start
    # ~1 ms per turn when the GIL is free; one turn per step (≥ 5 ms here) when it is held.
    assert turns > 0.25 * elapsed / 0.001, (turns, elapsed)


def test_ctrl_c_stops_a_run_at_the_next_step_with_the_state_intact():
    sim = small_dam(count=2000)
    # Python's own Ctrl-C handler: a process started in the background by a non-interactive
    # shell inherits SIGINT ignored, and then Python installs none and `interrupt_main` does
    # nothing.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    start = time.perf_counter()
    # A run of about 15 s of wall time: long past the interrupt, but finite, so that a lost
    # interrupt fails the test instead of hanging it.
    try:
        with pytest.raises(KeyboardInterrupt):
            sim.run(until=5.0)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.perf_counter() - start < 5.0
    assert 0 < sim.time < 5.0
    steps = sim.steps
    assert np.all(np.isfinite(sim.positions))
    # The state is a whole step: stepping goes on, and a checkpoint of it resumes.
    assert sim.step()["step"] == steps + 1
