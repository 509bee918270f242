"""The structure map, computed offline over a declared domain with the Python planner.

Nodes are uniform in ``log rho`` (see :mod:`crane_ocp.codegen.planner_program`). Along the grid each
node is solved by continuation: Newton on the switching times of the previous node's sequence,
from its scaled durations and multipliers, kept when it passes the certificate; a node where it
does not (the structure changes there) is solved by the full pipeline through the planner's
full path, whose certified refined structure becomes the node's. A node that neither certifies
is an error naming the parameters: the declared domain must then be narrowed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from crane_ocp.codegen.planner_program import MAX_ARCS, NEWTON_CAP, StructureMap
from crane_ocp.errors import ValidityError
from crane_ocp.planner import AccelerationPlanner, Plan, TransferPlanner
from crane_ocp.planner.switching import Sequence, certify, newton, switching_functions

__all__ = ["rho_ranges", "accel_map", "transfer_map", "Representative"]


@dataclass(frozen=True)
class Representative:
    """The physical parameters a node is solved at.

    Parameters
    ----------
    rope_length : float
        l (m).
    max_accel : float
        a_max (m/s^2).
    gravity : float
        g (m/s^2).
    """

    rope_length: float
    max_accel: float
    gravity: float

    @property
    def omega(self) -> float:
        """Pendulum frequency (rad/s)."""
        return math.sqrt(self.gravity / self.rope_length)


def rho_ranges(ranges: dict[str, tuple[float, float]], gravity: float
               ) -> tuple[tuple[float, float], tuple[float, float]]:
    """The extreme ``rho_v = w v / a`` and ``rho_d = w^2 D / a`` over the box ``ranges``.

    Parameters
    ----------
    ranges : dict
        ``(low, high)`` of ``rope_length``, ``max_speed``, ``max_accel`` and (for
        ``rho_d``) ``distance``, SI units.
    gravity : float
        g (m/s^2).
    """
    (l_low, l_high), (v_low, v_high) = ranges["rope_length"], ranges["max_speed"]
    a_low, a_high = ranges["max_accel"]
    w_low, w_high = math.sqrt(gravity / l_high), math.sqrt(gravity / l_low)
    rho_v = (w_low * v_low / a_high, w_high * v_high / a_low)
    d_low, d_high = ranges.get("distance", (1.0, 1.0))
    rho_d = (w_low**2 * d_low / a_high, w_high**2 * d_high / a_low)
    return rho_v, rho_d


def _axis(low: float, high: float, nodes: int) -> tuple[float, ...]:
    """``nodes`` values uniform in log, a little beyond [low, high] on both sides."""
    pad = 0.02 * (math.log(high) - math.log(low) + 1e-12)
    return tuple(float(x) for x in np.linspace(math.log(low) - pad, math.log(high) + pad,
                                               nodes))


def _sequence_of(plan: Plan, terminal: tuple[int, ...]) -> Sequence:
    return Sequence(tuple(int(s) for s in np.sign(plan.levels)),
                    tuple(int(b) for b in plan.cruise_bounds), terminal)


class _Continuation:
    """Node-by-node continuation with the full path as the fallback."""

    def __init__(self, parameters_of: Callable[..., np.ndarray], plan_of: Callable[..., Plan],
                 terminal: tuple[int, ...], omega: float, describe: Callable[..., str]) -> None:
        self.parameters_of = parameters_of
        self.plan_of = plan_of
        self.terminal = terminal
        self.omega = omega
        self.describe = describe
        self.sequences: list[Sequence] = []
        self.full_solves = 0

    def node(self, rho: tuple[float, ...],
             candidates: list[tuple[Sequence, np.ndarray]]) -> tuple[int, tuple[float, ...],
                                                                     Sequence, np.ndarray]:
        p = self.parameters_of(*rho)
        for sequence, z in candidates:
            functions = switching_functions(sequence)
            m = len(sequence)
            start = z.copy()
            start[:m] /= self.omega
            result = newton(functions, start[:m], p, NEWTON_CAP, multipliers=start[m:])
            if certify(functions, result, p).passed:
                return self._store(sequence, result.durations, result.multipliers)
        self.full_solves += 1
        plan = self.plan_of(*rho)
        if not plan.certified or not plan.sequence:
            raise ValidityError("domain", "the pipeline does not certify the node "
                                f"{self.describe(*rho)} ({plan.status}): narrow the ranges",
                                None)
        sequence = _sequence_of(plan, self.terminal)
        if len(sequence) > MAX_ARCS:
            raise ValidityError("domain", f"the optimum at {self.describe(*rho)} has "
                                f"{len(sequence)} arcs, more than {MAX_ARCS}: narrow the ranges",
                                None)
        return self._store(sequence, plan.durations, plan.multipliers)

    def _store(self, sequence: Sequence, durations: np.ndarray, multipliers: np.ndarray
               ) -> tuple[int, tuple[float, ...], Sequence, np.ndarray]:
        if sequence not in self.sequences:
            self.sequences.append(sequence)
        z = np.concatenate([np.asarray(durations) * self.omega, multipliers])
        return (self.sequences.index(sequence), tuple(float(v) for v in z), sequence, z)


def accel_map(ranges: dict[str, tuple[float, float]], gravity: float, *, nodes: int = 48,
              progress: Callable[[int, int], None] | None = None) -> StructureMap:
    """The acceleration problem's map over ``rho_v`` (bang-bang mode, from rest).

    Parameters
    ----------
    ranges : dict
        ``rope_length`` (m), ``max_speed`` (m/s), ``max_accel`` (m/s^2): ``(low, high)``.
    gravity : float
        g (m/s^2).
    nodes : int
        Grid nodes.
    progress : callable, optional
        Called with (done, total) after every node.

    Returns
    -------
    StructureMap
    """
    representative = _representative(ranges, gravity)
    w, a = representative.omega, representative.max_accel
    (low, high), _ = rho_ranges(ranges, gravity)
    axis = _axis(low, high, nodes)
    planner = AccelerationPlanner(rope_length=representative.rope_length, max_acceleration=a,
                                  gravity=gravity)

    def parameters(rho: float) -> np.ndarray:
        return planner.parameters(planner.start((0.0, 0.0, 0.0)), rho * a / w,
                                  representative.rope_length)

    def plan(rho: float) -> Plan:
        planner.reset()
        return planner.plan((0.0, 0.0, 0.0), rho * a / w)

    def describe(rho: float) -> str:
        return (f"rho_v = {rho:.4g} (l = {representative.rope_length:.4g} m, "
                f"v = {rho * a / w:.4g} m/s, a = {a:.4g} m/s^2)")

    walk = _Continuation(parameters, plan, planner.TERMINAL, w, describe)
    return _walk(walk, (axis,), progress)


def transfer_map(ranges: dict[str, tuple[float, float]], gravity: float, *,
                 nodes: tuple[int, int] = (24, 32),
                 progress: Callable[[int, int], None] | None = None) -> StructureMap:
    """The transfer's map over ``(rho_v, rho_d)`` (from rest to rest).

    Parameters
    ----------
    ranges : dict
        ``rope_length``, ``distance`` (m), ``max_speed`` (m/s), ``max_accel`` (m/s^2).
    gravity : float
        g (m/s^2).
    nodes : tuple of int
        Grid nodes along ``rho_v`` and ``rho_d``.
    progress : callable, optional
        Called with (done, total) after every node.

    Returns
    -------
    StructureMap
    """
    representative = _representative(ranges, gravity)
    w, a = representative.omega, representative.max_accel
    rho_v, rho_d = rho_ranges(ranges, gravity)
    axes = (_axis(*rho_v, nodes[0]), _axis(*rho_d, nodes[1]))
    planners: dict[float, TransferPlanner] = {}

    def planner_for(rv: float) -> TransferPlanner:
        if rv not in planners:
            planners[rv] = TransferPlanner(representative.rope_length, rv * a / w, a, gravity)
        return planners[rv]

    def parameters(rv: float, rd: float) -> np.ndarray:
        planner = planner_for(rv)
        return planner.parameters(np.zeros(4), rd * a / w**2, representative.rope_length)

    def plan(rv: float, rd: float) -> Plan:
        planner = planner_for(rv)
        planner.reset()
        return planner.plan((0.0, 0.0, 0.0, 0.0), rd * a / w**2)

    def describe(rv: float, rd: float) -> str:
        return (f"rho_v = {rv:.4g}, rho_d = {rd:.4g} (l = {representative.rope_length:.4g} m, "
                f"v = {rv * a / w:.4g} m/s, D = {rd * a / w**2:.4g} m, a = {a:.4g} m/s^2)")

    walk = _Continuation(parameters, plan, (0, 1, 2, 3), w, describe)
    return _walk(walk, axes, progress)


def _representative(ranges: dict[str, tuple[float, float]], gravity: float) -> Representative:
    (l_low, l_high), (a_low, a_high) = ranges["rope_length"], ranges["max_accel"]
    return Representative(math.sqrt(l_low * l_high), math.sqrt(a_low * a_high), gravity)


def _walk(walk: _Continuation, axes: tuple[tuple[float, ...], ...],
          progress: Callable[[int, int], None] | None) -> StructureMap:
    """Every node, row-major; each row continues from the node before it, the first node of
    a row from the first node of the row before."""
    shape = tuple(len(axis) for axis in axes)
    total = int(np.prod(shape))
    sequence_ids: list[int] = [0] * total
    seeds: list[tuple[float, ...]] = [()] * total
    states: dict[int, tuple[Sequence, np.ndarray]] = {}
    for flat in range(total):
        index = np.unravel_index(flat, shape)
        rho = tuple(math.exp(axis[i]) for axis, i in zip(axes, index, strict=True))
        if index[-1] > 0:
            previous = [states[flat - 1]]
        elif flat >= shape[-1]:
            previous = [states[flat - shape[-1]]]
        else:
            previous = []
        sequence_id, seed, sequence, z = walk.node(rho, previous)
        sequence_ids[flat], seeds[flat] = sequence_id, seed
        states[flat] = (sequence, z)
        if progress is not None:
            progress(flat + 1, total)
    # every cell's centre: a sequence none of its corners has (a small region between the
    # nodes) is kept as an extra point, which the planner seeds from when the corners fail
    extra: list[tuple[float, ...]] = []
    cells = [c for c in np.ndindex(*shape)
             if all(i < n - 1 for i, n in zip(c, shape, strict=True))]
    for cell in cells:
        corner_nodes = [int(np.ravel_multi_index(
            tuple(i + b for i, b in zip(cell, bits, strict=True)), shape))
            for bits in np.ndindex(*(2,) * len(shape))]
        rho = tuple(math.exp(0.5 * (axis[i] + axis[i + 1]))
                    for axis, i in zip(axes, cell, strict=True))
        candidates = [states[node] for node in corner_nodes]
        sequence_id, seed, sequence, z = walk.node(rho, candidates)
        if sequence_id not in {sequence_ids[node] for node in corner_nodes}:
            sequence_ids.append(sequence_id)
            seeds.append(seed)
            extra.append(tuple(i + 0.5 for i in cell))
    return StructureMap(tuple(axes), tuple(walk.sequences), tuple(sequence_ids), tuple(seeds),
                        tuple(extra))
