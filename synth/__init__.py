"""EMG-driven articulatory voice synthesis.

``synth`` couples the physics packages (``posture``, ``glottis``, ``tract``) and the data
package (``corpora``) and is what users touch: the ``synth`` command and this Python API::

    import synth
    cfg = synth.config.resolve({"duration_s": 0.5, "activation": {"LCA": 0.5, "IA": 0.5, "TA": 0.25, "CT": 0.1}})
    res = synth.synthesize(cfg)                    # signals in memory: res["p_out_Pa"], res["flow_m3_s"] ...
    cfg, rec, act = synth.emgrun.load_inputs(None) # the bundled |hi-hi-hi| (or a path to an EMG file)
    res = synth.synthesize(cfg, activation=synth.emgrun.activation_table(act))
    synth.analysis.run_measures(res.signals)       # voice onsets/offsets, F0, SPL, contact quotient ...
    synth.compare.compare("sim.wav", "recording.wav")  # the numbers of `synth compare`

Submodules are imported on first use, so ``import synth`` stays light.
"""

import importlib

from .exceptions import InputError, SimulationDiverged, SynthError

_SUBMODULES = ("analysis", "compare", "config", "emgrun", "experiments", "output", "pipeline", "posturing")

__all__ = ["InputError", "SimulationDiverged", "SynthError", "synthesize", *_SUBMODULES]


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name == "synthesize":
        return importlib.import_module(".pipeline", __name__).synthesize
    raise AttributeError(f"module 'synth' has no attribute {name!r}")
