"""A torsional stage's mesh histories from the run's own generated law, compiled and run over every sample
(docs/model.md section 12).

The post-processing needs every mesh's deflection (δ − e), its rate, its stiffness and its force at every
solver sample. :func:`mbs_models.kinematics.mesh_deflections_and_forces` computes them with numpy (about 0.25 s
on the full case: some forty passes over arrays of 275 000 × 3). Here the lines the run's kernel executed
(:func:`mbs_models.kernels.torsional_history_source`, the same emitters as the solver's force kernel) are
compiled to C (:mod:`mbs_models.kernel_native`) and run once per sample on the nodes' recorded coordinates:
one pass, the same law. The two agree to rounding (the kernel adds the reference motion Ω t inside, numpy to
the recorded angles first; ``tests/test_kernel_native.py``).
"""
from __future__ import annotations

import numpy as np

from .kinematics import MeshHistory, StageMeshLaw


def compiled_mesh_history(law: StageMeshLaw, reference_speeds, ring_turns: bool, time, deviations,
                          deviation_rates) -> MeshHistory | None:
    """Every mesh's history from the node coordinates as recorded (``deviations`` [rad] and their rates
    [rad/s], samples × (2 + N [+ 1]) in the stage's coordinate order, relative to the reference motion
    ``reference_speeds`` [rad/s] per coordinate, () for none), at ``time`` [s]; None when the law has a user's
    callable, the planets' reference speeds differ, or the compiled path is off or unavailable (the caller
    then takes :func:`mbs_models.kinematics.mesh_deflections_and_forces`)."""
    from . import kernel_native, kernels
    n = law.number_of_planets
    m = 2 + n + (1 if ring_turns else 0)
    q = np.asarray(deviations, dtype=float)  # any strides (the kernel reads views)
    w = np.asarray(deviation_rates, dtype=float)
    t = np.asarray(time, dtype=float)
    if q.ndim != 2 or q.shape[1] != m or w.shape != q.shape or t.shape != (q.shape[0],):
        return None
    ref = [float(x) for x in reference_speeds] if len(reference_speeds) else [0.0] * m
    if len(ref) != m or len(set(ref[2:2 + n])) > 1:
        return None
    desc = law.description((ref[0], ref[1], ref[2], ref[2 + n] if ring_turns else 0.0), ring_turns)
    if desc is None:
        return None
    source, _ = kernels.torsional_history_source(desc)
    runtime = tuple(kernels.runtime_arguments(desc).values())
    rows = kernel_native.history_rows(source, (m, m), len(runtime), n)
    if rows is None:
        return None
    # δ_sp − e, δ_rp − e, their rates, k_sp, k_rp, F_sp, F_rp: each samples × N
    out = np.empty((8, q.shape[0], n))
    kernel_native.run_rows(rows, t, q, w, runtime, out)
    return MeshHistory(t, *out)
