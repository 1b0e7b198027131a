"""eddy — smoothed-particle hydrodynamics in 2D and 3D, from Python.

The simulator is eddy's Rust library (Müller, Charypar & Gross 2003 SPH and divergence-free
SPH on a parallel neighbour grid); this package drives it with numpy arrays in and out::

    import eddy
    sim = eddy.Simulation.preset("dam-break-2d", {"particles.count": 4000})
    frames = []
    sim.run(until=0.5, every=0.05, callback=lambda s: frames.append(s.positions.copy()))
    sim.positions          # (N, 2) float32, read-only, row i = particle i
    sim.image()            # the frame as eddy run draws it (Jupyter shows it)

Scenes are the CLI's: the presets (``eddy.presets()``), scene files (``from_file``) and TOML
strings (``from_toml``), with the ``--set`` keys as a dict of overrides. Errors are
``eddy.SceneError`` (with ``.line``, ``.column``, ``.field``) and ``eddy.SimulationError``
(with ``.step`` and ``.hint``), both ``eddy.EddyError``.
"""

import numpy as _np

from ._eddy import (  # noqa: F401
    DEFAULT_PRESET,
    Simulation,
    __version__,
    encode_png,
    presets,
    validate,
    validation_cases,
)
from ._errors import (  # noqa: F401
    EddyError,
    FileError,
    InternalError,
    SceneError,
    SimulationError,
    StateError,
)


class Image(_np.ndarray):
    """An RGB picture, an (H, W, 3) uint8 numpy array that Jupyter shows inline
    (``_repr_png_``); ``save(path)`` writes it as PNG."""

    def _repr_png_(self):
        return encode_png(_np.ascontiguousarray(self, dtype=_np.uint8))

    def save(self, path):
        """Writes the picture as a PNG file."""
        with open(path, "wb") as f:
            f.write(self._repr_png_())


def export_lagrangebench(folder, make_simulation, **kwargs):
    """Writes a LagrangeBench dataset (train.h5, valid.h5, test.h5, metadata.json) of
    trajectories simulated by eddy; see ``eddy.lagrangebench.export`` for the arguments.
    Needs h5py."""
    from . import lagrangebench

    return lagrangebench.export(folder, make_simulation, **kwargs)


__all__ = [
    "DEFAULT_PRESET",
    "EddyError",
    "FileError",
    "Image",
    "InternalError",
    "SceneError",
    "Simulation",
    "SimulationError",
    "StateError",
    "encode_png",
    "export_lagrangebench",
    "presets",
    "validate",
    "validation_cases",
]
