"""Generated code at run time: verify, load, compile and call the evaluators in generated/.

Layers, bottom-up: :mod:`~parakin.runtime.cache` (the per-user cache folder),
:mod:`~parakin.runtime.tolerances` (the screening numbers shared with C),
:mod:`~parakin.runtime.artifacts` (generated files, checked against their manifest),
:mod:`~parakin.runtime.c_build` (compile and load one C library),
the C status writers (``c_status``, ``c_blocked_status``), :mod:`~parakin.runtime.evaluators`
(one call on NumPy, CasADi or C), and above them the C paths that reuse that loader
(``c_chunked``, ``c_call_slots``, ``c_forward``, ``c_condition``), threads,
the description cache and the exported C library.

Nothing here imports :mod:`parakin.mechanism` or :mod:`parakin.core`: the policy of
what a valid result is lives above, in :mod:`parakin.core`.
"""
