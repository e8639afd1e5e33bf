"""The studies: what flexarm computes over many runs of the core.

``compare`` (strategies side by side), ``optimal`` (the self-motion planned over the whole
motion), ``sweep`` (grids of runs on processes or Dask), ``replay`` (a plan's torques on the
full plant), ``validate`` (against Exudyn), ``selfmotion`` (the self-motion manifold of a
fixed tip), ``linearize`` (the state-space model about rest) and ``reproduce`` (the paper's
example).  They talk to the core only through :mod:`flexarm.runner` and
:mod:`flexarm.outputs`; ``common`` holds what several of them share.
"""
