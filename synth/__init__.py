"""EMG-driven articulatory voice synthesis.

``synth`` couples the physics packages (``posture``, ``glottis``, ``tract``) and the data
package (``corpora``) and is what users touch: the Python API below and the ``synth`` command.
"""

from .exceptions import InputError, SimulationDiverged, SynthError

__all__ = ["InputError", "SimulationDiverged", "SynthError"]
