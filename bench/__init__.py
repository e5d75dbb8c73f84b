"""``ember bench``: the engine's frame budgets, measured beside NumPy in the same process.

One module per series (:mod:`bench.ballistic`, :mod:`bench.cloth`,
:mod:`bench.splatting`, :mod:`bench.presets`), each with its NumPy
counterpart (``*_numpy``) whose result is checked against the engine's
before either is timed; :mod:`bench.compile_times` measures kernel
compilation in fresh processes, :mod:`bench.measure` holds the timing,
bandwidth and fitting helpers and :mod:`bench.suite` runs everything and
writes the table and the JSON. Nothing runs at import.
"""
