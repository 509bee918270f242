"""Switching structure: arc detection, refinement, and a certificate from the minimum principle.

A grid solution of a time-optimal problem is only as good as its grid: the switching times
fall inside control intervals. This package

1. detects the arc sequence of every input and estimates each switching time below the grid
   spacing (:mod:`.detection`, :func:`detect_structure`);
2. re-solves the problem with one stage per arc and the arc durations free
   (:mod:`.refinement`, :func:`refine`, :func:`repaired_structure`);
3. verifies the refined solution (:mod:`.certificate`, :class:`Certificate`): terminal
   conditions by independent re-simulation, and the switching function
   ``sigma_j = lambda^T df/du_j`` of the minimum principle (Hong et al. eq. (16)-(17)) from the
   costates, which must vanish at every switching time and have the sign that selects the
   bound on every bound arc.

The same mechanism serves any model and any multi-stage problem: arcs are found per stage
and per input, and the arcs of all inputs are merged.
"""

from __future__ import annotations

from crane_ocp.structure.certificate import (
    FUNCTION_CACHE_SIZE,
    Certificate,
    certify,
    switch_time_errors,
)
from crane_ocp.structure.detection import (
    FIXED,
    INTERIOR,
    LOWER,
    PATH,
    UPPER,
    Arc,
    Structure,
    detect_structure,
)
from crane_ocp.structure.refinement import (
    BUILT_CACHE_SIZE,
    GUESSES,
    MAX_REPAIRS,
    REFINE_ITERATIONS,
    Refinement,
    refine,
    repaired_structure,
)

__all__ = ["Arc", "Structure", "Certificate", "Refinement", "detect_structure", "refine",
           "certify", "repaired_structure", "switch_time_errors", "UPPER", "LOWER", "INTERIOR",
           "FIXED", "PATH", "REFINE_ITERATIONS", "MAX_REPAIRS", "GUESSES", "FUNCTION_CACHE_SIZE",
           "BUILT_CACHE_SIZE"]
