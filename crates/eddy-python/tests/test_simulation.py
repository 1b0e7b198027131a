"""The Simulation API: scenes in, state out, stepping, running, frames, checkpoints."""

import gc
import json
import math
import os
import time

import numpy as np
import pytest

import eddy
from conftest import small_dam


def test_presets_list_the_builtin_scenes():
    presets = eddy.presets()
    assert list(presets)[0] == eddy.DEFAULT_PRESET == "dam-break-2d"
    assert "dam-break-3d" in presets and "hydrostatic-tank-2d" in presets
    assert all(isinstance(d, str) and d for d in presets.values())


def test_preset_with_overrides_sets_the_scene():
    sim = eddy.Simulation.preset("dam-break-2d", {"particles.count": 600, "solver.method": "dfsph"})
    assert sim.dimension == 2
    assert sim.solver == "dfsph"
    assert 500 < sim.particle_count < 700
    assert sim.time == 0.0 and sim.steps == 0
    assert sim.name == "dam-break-2d"
    assert "method = \"dfsph\"" in sim.scene
    # The same overrides as a list of --set strings.
    same = eddy.Simulation.preset("dam-break-2d", ["particles.count=600", "solver.method=dfsph"])
    assert np.array_equal(same.positions, sim.positions)


def test_default_constructor_is_the_default_preset():
    sim = eddy.Simulation(overrides={"particles.count": 300})
    assert sim.name == "dam-break-2d"


def test_from_file_and_from_toml_read_the_scene_format(tmp_path):
    text = eddy.Simulation.preset("dam-break-2d", {"particles.count": 300}).scene
    path = tmp_path / "tank.toml"
    path.write_text(text)
    from_file = eddy.Simulation.from_file(path, {"duration": 1.0})
    from_text = eddy.Simulation.from_toml(text, {"duration": 1.0}, name="tank")
    assert from_file.name == "tank" and from_text.name == "tank"
    assert from_file.duration == from_text.duration == 1.0
    assert np.array_equal(from_file.positions, from_text.positions)


def test_step_reports_what_happened(dam):
    report = dam.step()
    keys = ("step", "time", "dt", "max_speed", "max_density_error", "mean_density_error", "p99_density_error")
    for key in keys + ("iterations",):
        assert key in report, key
    assert report["step"] == 1 == dam.steps
    assert report["time"] == dam.time > 0
    assert report["iterations"] == 0
    start = time.perf_counter()
    timed = dam.step()
    assert 0 < timed["step_time"] <= time.perf_counter() - start
    dfsph = eddy.Simulation.preset("dam-break-2d", {"particles.count": 400, "solver.method": "dfsph"})
    r = dfsph.step()
    assert r["iterations"] == r["density_iterations"] + r["divergence_iterations"] > 0
    assert isinstance(r["converged"], bool)
    assert r["density_solve_peak_error"] >= r["density_solve_error"]
    assert r["above_peak_tolerance"] >= 0


def test_state_arrays_have_the_documented_shapes(dam):
    n = dam.particle_count
    assert dam.positions.shape == (n, 2) and dam.positions.dtype == np.float32
    assert dam.velocities.shape == (n, 2) and dam.velocities.dtype == np.float32
    assert dam.density.shape == (n,) and dam.pressure.shape == (n,)
    assert np.array_equal(dam.ids, np.arange(n, dtype=np.uint32))
    assert dam.boundary_positions.shape == (dam.boundary_count, 2) and dam.boundary_count > 0
    lo, hi = dam.domain
    assert lo == (0.0, 0.0) and hi == (4.0, 3.0)
    assert dam.periodic == (False, False)
    assert dam.support_radius > dam.spacing > 0


def test_arrays_are_read_only_and_one_copy_per_step(dam):
    a = dam.positions
    assert not a.flags.writeable
    with pytest.raises(ValueError):
        a[0, 0] = 1.0
    # The same step: the same array, no copy.
    b = dam.positions
    assert b is a
    assert b.__array_interface__["data"][0] == a.__array_interface__["data"][0]
    dam.step()
    c = dam.positions
    assert c is not a
    assert c.__array_interface__["data"][0] != a.__array_interface__["data"][0]


def test_an_array_taken_before_step_keeps_its_values(dam):
    before = dam.positions
    saved = before.copy()
    velocities = dam.velocities
    for _ in range(30):
        dam.step()
    gc.collect()
    # Still valid memory holding the values of its step (the world re-sorted its particles
    # meanwhile), and the new state moved on.
    assert np.array_equal(before, saved)
    assert not np.array_equal(dam.positions, saved)
    assert np.all(np.isfinite(velocities))
    # And after the simulation itself is gone.
    del dam
    gc.collect()
    assert np.array_equal(before, saved)


def test_rows_follow_particle_ids_across_resorts(dam):
    """Row i is the same particle in every step: over a few steps no row jumps farther than
    the particles can move, although the world re-sorts its arrays."""
    last = dam.positions.copy()
    for _ in range(20):
        r = dam.step()
        now = dam.positions
        assert np.abs(now - last).max() <= r["max_speed"] * r["dt"] * 1.01 + 1e-6
        last = now.copy()


def test_set_positions_and_velocities_validate_and_copy_in(dam):
    x = dam.positions.astype(np.float64) + [0.01, 0.0]
    dam.set_positions(x)
    assert np.allclose(dam.positions, x, atol=1e-6)
    v = np.zeros((dam.particle_count, 2))
    v[:, 0] = 0.5
    dam.set_velocities(v)
    assert np.array_equal(dam.velocities, v.astype(np.float32))
    dam.step()
    assert dam.velocities[:, 0].mean() > 0.3
    with pytest.raises(eddy.StateError, match=r"shape \[3, 2\] given: \(\d+, 2\) is needed"):
        dam.set_positions(np.zeros((3, 2)))
    bad = dam.positions.copy()
    bad[5, 1] = np.nan
    with pytest.raises(eddy.StateError, match="particle 5 has a non-finite value"):
        dam.set_positions(bad)
    bad = dam.positions.copy()
    bad[7] = (100.0, 1.0)
    with pytest.raises(eddy.StateError, match="particle 7 at .* is outside the domain"):
        dam.set_positions(bad)
    with pytest.raises(TypeError):
        dam.set_velocities("fast")


def test_run_calls_back_at_the_frame_times():
    sim = small_dam()
    times = []
    frames = []

    def grab(s):
        times.append(s.time)
        frames.append(s.positions.copy())

    summary = sim.run(until=0.1, every=0.02, callback=grab)
    assert summary["status"] == "ok"
    assert sim.time >= 0.1
    assert summary["steps"] == sim.steps > 0
    assert summary["calls"] == len(times) == 6
    assert times[0] == 0.0
    for k, t in enumerate(times[1:], start=1):
        assert k * 0.02 - 1e-12 <= t < k * 0.02 + 1e-3
    assert not np.array_equal(frames[0], frames[-1])
    # Continuing does not repeat the last multiple.
    more = []
    sim.run(until=0.14, every=0.02, callback=lambda s: more.append(s.time))
    assert len(more) == 2 and more[0] >= 0.12 - 1e-12


def test_a_callback_returning_false_stops_the_run():
    sim = small_dam()
    summary = sim.run(until=1.0, every=0.01, callback=lambda s: s.time < 0.03)
    assert summary["status"] == "stopped by the callback"
    assert 0.03 <= sim.time < 0.05


def test_run_checks_its_arguments(dam):
    with pytest.raises(ValueError, match="every=-1"):
        dam.run(until=0.1, every=-1.0, callback=print)
    with pytest.raises(ValueError, match="need every="):
        dam.run(until=0.1, callback=print)
    with pytest.raises(TypeError, match="callable"):
        dam.run(until=0.1, every=0.1, callback=3)


def test_run_and_step_take_the_same_steps():
    a, b = small_dam(), small_dam()
    a.run(until=0.05)
    while b.time < 0.05:
        b.step()
    assert a.steps == b.steps
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.velocities, b.velocities)


def test_parameters_are_the_derived_ones(dam):
    p = dam.parameters
    assert math.isclose(p["support_radius"], dam.support_radius, rel_tol=1e-6)
    assert p["rest_density"] == 1000.0
    assert p["mass"] > 0
    rows = dam.explain()
    assert {"name", "value", "unit", "rule"} <= set(rows[0])
    assert any(r["name"] == "mass" and r["unit"] == "kg" for r in rows)


def test_write_frame_writes_the_cli_formats(dam, tmp_path):
    dam.step()
    for ext in ("vtu", "ply", "csv", "png"):
        path = tmp_path / f"f.{ext}"
        dam.write_frame(path)
        assert path.stat().st_size > 100
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = np.loadtxt(tmp_path / "f.csv", delimiter=",", skiprows=1)
    assert rows.shape == (dam.particle_count, 7)
    assert np.allclose(rows[:, 1:3], dam.positions, atol=1e-6)
    with pytest.raises(ValueError, match=r"\.vtu, \.ply, \.csv or \.png"):
        dam.write_frame(tmp_path / "f.xyz")
    with pytest.raises(eddy.FileError, match="writing"):
        dam.write_frame(tmp_path / "no" / "such" / "folder" / "f.vtu")


def test_checkpoint_and_resume_continue_bit_identically(tmp_path):
    for method in ("muller2003", "dfsph"):
        sim = eddy.Simulation.preset("dam-break-2d", {"particles.count": 500, "solver.method": method})
        for _ in range(25):
            sim.step()
        path = tmp_path / f"{method}.bin"
        sim.checkpoint(path)
        for _ in range(25):
            sim.step()
        resumed = eddy.Simulation.resume(path)
        assert resumed.steps == 25 and resumed.solver == method
        for _ in range(25):
            resumed.step()
        assert resumed.time == sim.time
        assert np.array_equal(resumed.positions, sim.positions)
        assert np.array_equal(resumed.velocities, sim.velocities)
    with pytest.raises(eddy.FileError, match="not an eddy checkpoint"):
        (tmp_path / "junk.bin").write_bytes(b"hello")
        eddy.Simulation.resume(tmp_path / "junk.bin")


def test_surface_2d_is_closed_polygons(dam):
    polygons = dam.surface()
    assert polygons and all(p.ndim == 2 and p.shape[1] == 2 for p in polygons)

    def area(p):
        x, y = p[:, 0].astype(np.float64), p[:, 1].astype(np.float64)
        return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)

    # The 1 m × 2 m column: the surface's area is the fluid's.
    assert abs(sum(area(p) for p in polygons) - 2.0) < 0.1
    with pytest.raises(ValueError, match="iso=2"):
        dam.surface(iso=2.0)


def test_surface_3d_is_a_triangle_mesh():
    sim = eddy.Simulation.preset("dam-break-3d", {"particles.count": 1500})
    vertices, triangles, normals = sim.surface()
    assert vertices.shape[1] == 3 and normals.shape == vertices.shape
    assert triangles.dtype == np.uint32 and triangles.shape[1] == 3
    assert triangles.max() < len(vertices)
    lo, hi = sim.domain
    assert np.all(vertices >= np.array(lo) - sim.support_radius)


def test_image_is_an_rgb_array_jupyter_shows(dam):
    image = dam.image(width=320)
    assert isinstance(image, eddy.Image) and isinstance(image, np.ndarray)
    assert image.dtype == np.uint8 and image.shape[1] == 320 and image.shape[2] == 3
    assert image.std() > 10  # not a blank picture
    assert image._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"
    assert dam._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"
    by_pressure = dam.image(width=320, color_by="pressure")
    assert not np.array_equal(by_pressure, image)
    with pytest.raises(ValueError, match="color_by"):
        dam.image(color_by="colour")


def test_repr_and_help_say_what_it_is(dam):
    assert "dam-break-2d" in repr(dam) and "2D" in repr(dam)
    doc = eddy.Simulation.__doc__
    assert "Simulation.preset" in doc
    assert "KeyboardInterrupt" in eddy.Simulation.run.__doc__


def test_validate_runs_a_quick_case(tmp_path):
    assert "hydrostatic-2d" in eddy.validation_cases()
    result = eddy.validate("hydrostatic-2d", quick=True, out=tmp_path)
    assert result["case"] == "hydrostatic-2d"
    assert result["passed"] is True
    assert 0 <= result["measure"] <= result["tolerance"]
    assert result["figures"]
    assert all(os.path.exists(f) for f in result["files"])
    with pytest.raises(ValueError, match="no validation case"):
        eddy.validate("no-such-case")


def test_summary_json_is_plain_python(dam):
    json.dumps(dam.run(until=0.01))
