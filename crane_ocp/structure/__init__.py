"""Switching structure: arc detection, refinement, and a certificate from the minimum principle.

A grid solution's switching times fall inside control intervals. :mod:`.detection` finds the
arc sequence of every input with sub-grid switching times (:func:`detect_structure`);
:mod:`.refinement` re-solves with one stage per arc and free arc durations (:func:`refine`);
:mod:`.certificate` checks the result by re-simulation and the minimum principle (Hong et al.
eq. (16)-(17)) on the whole horizon (:class:`Certificate`). Any model, any multi-stage problem.
State bounds of order 2 (a sway limit) are met at touch points and on boundary arcs, and the
certificate checks the costate jumps there and the re-simulated state between the nodes.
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
