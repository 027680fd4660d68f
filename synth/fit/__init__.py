"""``synth fit``: the larynx fitted to a recording (see docs/fitting.md).

:mod:`synth.fit.config` reads FIT.toml (the parameters, their bounds, the objective's weights),
:mod:`synth.fit.objective` builds the objective from :mod:`synth.measures.compare`'s measures,
:mod:`synth.fit.score` is the parametric laryngeal score of a fit without EMG, and
:mod:`synth.fit.run` runs CMA-ES (Hansen & Ostermeier 2001) over evaluations on Dask.
"""
