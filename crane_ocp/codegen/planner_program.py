"""The embedded planner as a :class:`~crane_ocp.codegen.instructions.Module`: structure map,
Newton on the switching times and the certificate, from the Python planner's expressions.

For every arc sequence of the structure map, the KKT residual and Jacobian and the
certificate's quantities are the CasADi functions of
:func:`crane_ocp.planner.switching.switching_functions` (the ones the Python planner
evaluates), turned into straight-line code by :func:`~crane_ocp.codegen.instructions.from_casadi`.
Around them this module writes, once per sequence, the same Newton iteration as
:func:`crane_ocp.planner.switching.newton` (a dense solve by Gaussian elimination with partial
pivoting instead of LAPACK, the same step shortening and cap) and the same certificate as
:func:`crane_ocp.planner.switching.certify`; and, once per problem, the domain check, the look-up
of the structure map (seeds interpolated in the dimensionless parameters) and the safe plan.

The problems scale: in units of ``1/w`` (time, ``w = sqrt(g/l)``) and ``a_max`` (acceleration)
the acceleration problem depends on ``rho_v = w v_max / a_max`` alone, and the transfer from
rest on ``rho_v`` and ``rho_d = w^2 D / a_max``. The map is tabulated on a grid uniform in
``log rho`` with, per node, the optimal sequence and ``(w h, lambda)`` (scaled durations and the
dimensionless multipliers).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence as Sequence_
from dataclasses import dataclass

import numpy as np

from crane_ocp.codegen.instructions import (
    Assign,
    Binary,
    Break,
    Call,
    Const,
    Expression,
    For,
    Function,
    If,
    Index,
    Module,
    Name,
    Parameter,
    Return,
    Select,
    Statement,
    Table,
    Unary,
    Variable,
    from_casadi,
)
from crane_ocp.planner.switching import (
    DENSE_FRACTIONS,
    SIGN_TOLERANCE,
    TERMINAL_TOLERANCE,
    VANISHING,
    Sequence,
    switching_functions,
)

__all__ = ["MAX_ARCS", "STATUS", "StructureMap", "planner_module"]

#: Arcs a generated plan holds at most (``CRANE_MAX_ARCS``).
MAX_ARCS = 16
#: The status codes of the generated planner.
STATUS = {
    0: "certified: terminal conditions by exact propagation (scaled residual <= 1e-9), speed "
       "and acceleration limits, and the minimum principle's signs on every arc",
    1: "outside the declared domain: out holds a safe plan (a ZV-shaped move)",
    2: "Newton did not converge within its iteration cap: out holds a safe plan",
    3: "Newton converged but no candidate structure passed the certificate: out holds a safe "
       "plan",
    4: "invalid input (NaN, infinite, not positive, or out is NULL): out holds no motion",
}
#: Newton step cap of the generated planner, per candidate structure.
NEWTON_CAP = 30
#: Convergence threshold on max |KKT residual| (as :func:`~crane_ocp.planner.switching.newton`).
NEWTON_TOLERANCE = 1e-12
#: Parameter-vector length (:data:`crane_ocp.planner.switching.PARAMETERS`).
N_PARAMETERS = 14
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class StructureMap:
    """The optimal arc sequence and scaled seeds on a grid of the dimensionless parameters.

    Attributes
    ----------
    axes : tuple of tuple of float
        Grid nodes of each dimension, in ``log rho`` (``rho_v``, then ``rho_d`` for the
        transfer), uniform.
    sequences : tuple of Sequence
        The distinct sequences.
    node_sequence : tuple of int
        Per node (row-major over the axes), the index into ``sequences``.
    node_seed : tuple of tuple of float
        Per node, ``(w h_1, ..., w h_m, lambda_1, ..., lambda_n)``.
    extra_positions : tuple of tuple of float
        Grid positions (in node steps) of extra points after the nodes in ``node_sequence``
        and ``node_seed``: cell centres whose sequence none of the cell's corners has.
    """

    axes: tuple[tuple[float, ...], ...]
    sequences: tuple[Sequence, ...]
    node_sequence: tuple[int, ...]
    node_seed: tuple[tuple[float, ...], ...]
    extra_positions: tuple[tuple[float, ...], ...] = ()

    @property
    def width(self) -> int:
        """Entries per node of the seed table (the longest ``m + n``)."""
        return max(len(s) + s.conditions for s in self.sequences)


def _v(name: str) -> Name:
    return Name(name)


def _at(array: str, index: Expression | int) -> Index:
    return Index(array, Const(index) if isinstance(index, int) else index)


def _fabs(x: Expression) -> Unary:
    return Unary("fabs", x)


def _fmax(x: Expression, y: Expression) -> Binary:
    return Binary("fmax", x, y)


def _fmin(x: Expression, y: Expression) -> Binary:
    return Binary("fmin", x, y)


def _loop(counter: str, stop: Expression | int, body: Sequence_[Statement],
          start: Expression | int = 0) -> For:
    return For(counter, Const(start) if isinstance(start, int) else start,
               Const(stop) if isinstance(stop, int) else stop, tuple(body))


def _solver(size: int, prefix: str) -> Function:
    """``solve_<size>(A, b, x)``: ``A x = b`` by Gaussian elimination with partial pivoting
    (``A`` column-major, overwritten with ``b``); returns 1 when a pivot is zero."""
    n = size
    a, b, x = "matrix", "rhs", "solution"
    col, row, k, piv = _v("col"), _v("row"), _v("k"), _v("pivot")

    def cell(r: Expression, c: Expression) -> Index:
        return Index(a, r + c * n)

    swap: list[Statement] = [_loop("k", n, [Assign(_v("held"), cell(col, k)),
                           Assign(cell(col, k), cell(piv, k)), Assign(cell(piv, k), _v("held"))]),
            Assign(_v("held"), Index(b, col)), Assign(Index(b, col), Index(b, piv)),
            Assign(Index(b, piv), _v("held"))]
    eliminate = _loop("row", n, [
        Assign(_v("factor"), cell(row, col) / cell(col, col)),
        _loop("k", n, [Assign(cell(row, k), cell(row, k) - _v("factor") * cell(col, k))],
              start=col),
        Assign(Index(b, row), Index(b, row) - _v("factor") * Index(b, col))], start=col + 1)
    forward = _loop("col", n, [
        Assign(piv, col), Assign(_v("best"), _fabs(cell(col, col))),
        _loop("row", n, [If(_fabs(cell(row, col)).gt(_v("best")),
                            (Assign(_v("best"), _fabs(cell(row, col))), Assign(piv, row)))],
              start=col + 1),
        If(_v("best").le(0.0), (Return(Const(1)),)),
        If(Binary("!=", piv, col), tuple(swap)),
        eliminate])
    back = _loop("k", n, [
        Assign(row, (n - 1) - k), Assign(_v("held"), Index(b, row)),
        _loop("col", n, [Assign(_v("held"), _v("held") - cell(row, col) * Index(x, col))],
              start=row + 1),
        Assign(Index(x, row), _v("held") / cell(row, row))])
    return Function(
        f"{prefix}solve_{n}",
        (Parameter(a, n * n, writes=True), Parameter(b, n, writes=True),
         Parameter(x, n, writes=True)),
        (Variable("col", integer=True), Variable("row", integer=True),
         Variable("k", integer=True), Variable("pivot", integer=True), Variable("best"),
         Variable("factor"), Variable("held")),
        (forward, back, Return(Const(0))),
        doc=f"solve a dense {n} x {n} system by Gaussian elimination with partial pivoting")


def _sequence_functions(index: int, sequence: Sequence, prefix: str) -> tuple[Function, ...]:
    """The KKT and check functions of ``sequence`` and its Newton-and-certificate function
    ``crane_newton_<index>(p, z)``: 0 certified, 2 not converged, 3 not certified."""
    functions = switching_functions(sequence)
    m, n = len(sequence), sequence.conditions
    size = m + n
    kkt = from_casadi(functions.kkt, f"{prefix}kkt_{index}")
    ends = from_casadi(functions.ends, f"{prefix}ends_{index}")
    arcs = tuple(from_casadi(f, f"{prefix}switching_{index}_{arc}")
                 for arc, f in enumerate(functions.arc_switching))
    fractions = len(DENSE_FRACTIONS)
    if not np.array_equal(DENSE_FRACTIONS, (np.arange(fractions) + 0.5) / fractions):
        raise ValueError("the certificate's fractions are no longer (k + 1/2) / n: update the "
                         "generated loop")
    p, z = "parameters", "unknowns"
    k, it = _v("k"), _v("iteration")
    norm_f: list[Statement] = [Assign(_v("residual"), Const(0.0)),
              _loop("k", size, [Assign(_v("residual"),
                                       _fmax(_v("residual"), _fabs(Index("value", k))))])]
    step: list[Statement] = [_loop("k", size, [Assign(Index("rhs", k), -Index("value", k))]),
            Call(f"{prefix}solve_{size}", (_v("jacobian"), _v("rhs"), _v("newton_step")),
                 _v("singular")),
            If(Binary("!=", _v("singular"), Const(0)), (Break(),)),
            Assign(_v("ratio"), Const(1.0)),
            _loop("k", m, [If(Index("newton_step", k).lt(0.0), (Assign(
                _v("ratio"), _fmin(_v("ratio"), -0.9 * Index(z, k) / Index("newton_step", k))),))]),
            _loop("k", size, [Assign(Index(z, k),
                                     Index(z, k) + _v("ratio") * Index("newton_step", k))])]
    newton: list[Statement] = [Assign(_v("converged"), Const(0)), Assign(_v("singular"), Const(0)),
              _loop("iteration", NEWTON_CAP + 1, [
                  Call(kkt.name, (_v(z), _v(p), _v("value"), _v("jacobian"))),
                  *norm_f,
                  If(_v("residual").le(NEWTON_TOLERANCE),
                     (Assign(_v("converged"), Const(1)), Break())),
                  If(it.equals(Const(NEWTON_CAP)), (Break(),)),
                  *step]),
              If(_v("converged").equals(Const(0)), (Return(Const(2)),))]
    period = TWO_PI * Unary("sqrt", _at(p, 8) / _at(p, 9))
    vmax = _fmax(_fabs(_at(p, 12)), _fabs(_at(p, 13)))
    need = [b if b else u for u, b in zip(sequence.levels, sequence.bounds, strict=True)]
    certificate: list[Statement] = [
        _loop("k", m, [If(Index(z, k).lt(VANISHING * period), (Return(Const(3)),))]),
        Call(ends.name, (_v(z), _v(p), _v("conditions"), _v("speeds"))),
        _loop("k", n, [If(_fabs(Index("conditions", k)).gt(TERMINAL_TOLERANCE),
                          (Return(Const(3)),))]),
        Assign(_v("slack"), 1e-9 * vmax),
        _loop("k", m, [If(Index("speeds", k).gt(_at(p, 13) + _v("slack"))
                          | Index("speeds", k).lt(_at(p, 12) - _v("slack")),
                          (Return(Const(3)),))]),
        *[_loop("k", fractions, [
            Assign(_at("fraction", 0), (Unary("real", k) + 0.5) / float(fractions)),
            Call(arc.name, (_v(z), _v(p), _v("fraction"), _v("switching_value"))),
            Assign(Index("switching", Const(i) + k * m), _at("switching_value", 0))])
          for i, arc in enumerate(arcs)],
        Assign(_v("largest"), Const(0.0)),
        _loop("k", m * fractions, [Assign(_v("largest"), _fmax(_v("largest"),
                                                              _fabs(Index("switching", k))))]),
        If(_v("largest").le(0.0), (Assign(_v("largest"), Const(1.0)),)),
    ]
    # switching is the m x fractions matrix, column-major: arc i, fraction f at i + m f
    for arc, sign in enumerate(need):
        certificate.append(_loop("k", fractions, [If(
            (float(sign) * Index("switching", Const(arc) + k * m)).gt(
                SIGN_TOLERANCE * _v("largest")), (Return(Const(3)),))]))
    entries = sequence.entries
    if entries:
        terminal = len(sequence.terminal)
        certificate += [Assign(_v("largest"), Const(0.0)),
                        _loop("k", n, [Assign(_v("largest"), _fmax(
                            _v("largest"), _fabs(Index(z, Const(m) + k))))]),
                        If(_v("largest").le(0.0), (Assign(_v("largest"), Const(1.0)),))]
        for position, arc in enumerate(entries):
            value = float(sequence.bounds[arc]) * _at(z, m + terminal + position)
            certificate.append(If(value.lt(-SIGN_TOLERANCE * _v("largest")),
                                  (Return(Const(3)),)))
    body: tuple[Statement, ...] = (*newton, *certificate, Return(Const(0)))
    newton_function = Function(
        f"{prefix}newton_{index}", (Parameter(p, N_PARAMETERS), Parameter(z, size, writes=True)),
        (Variable("value", size), Variable("jacobian", size * size), Variable("rhs", size),
         Variable("newton_step", size), Variable("conditions", n), Variable("speeds", m),
         Variable("switching", m * fractions), Variable("k", integer=True),
         Variable("iteration", integer=True), Variable("converged", integer=True),
         Variable("singular", integer=True), Variable("residual"), Variable("ratio"),
         Variable("slack"), Variable("largest"), Variable("fraction", 1),
         Variable("switching_value", 1)),
        body, doc=f"Newton and certificate on the arcs {sequence.label}")
    return (kkt, ends, *arcs, newton_function)


def _zv_move(rise: Expression, cruise: Expression | None, half_period: Expression,
             amax: Expression) -> list[Statement]:
    """Arcs of a ZV-shaped speed change (or rest-to-rest move) into ``levels``/``switches``
    and ``n_arcs``/``final_time`` (the caller's locals): the trapezoid ``+a for rise, 0 for
    cruise, -a for rise`` (no cruise for a speed change) convolved with impulses 1/2 at 0 and
    at half a period, so the linear pendulum ends at rest."""
    pulses: list[tuple[Expression, Expression]] = []   # (start time, level change)
    pulses += [(Const(0.0), amax * 0.5), (half_period, amax * 0.5),
               (rise, -amax * 0.5), (rise + half_period, -amax * 0.5)]
    if cruise is not None:
        down = rise + cruise
        pulses += [(down, -amax * 0.5), (down + half_period, -amax * 0.5),
                   (down + rise, amax * 0.5), (down + rise + half_period, amax * 0.5)]
    # the breakpoints sorted at run time by insertion (few pulses, no loop over arcs needed)
    count = len(pulses)
    statements: list[Statement] = []
    for i, (when, change) in enumerate(pulses):
        statements += [Assign(_at("pulse_time", i), when), Assign(_at("pulse_change", i), change)]
    statements.append(_loop("k", count, [_loop("row", count - 1, [If(
        Index("pulse_time", _v("row") + 1).lt(Index("pulse_time", _v("row"))), (
            Assign(_v("held"), Index("pulse_time", _v("row"))),
            Assign(Index("pulse_time", _v("row")), Index("pulse_time", _v("row") + 1)),
            Assign(Index("pulse_time", _v("row") + 1), _v("held")),
            Assign(_v("held"), Index("pulse_change", _v("row"))),
            Assign(Index("pulse_change", _v("row")), Index("pulse_change", _v("row") + 1)),
            Assign(Index("pulse_change", _v("row") + 1), _v("held"))))])]))
    statements += [
        Assign(_v("n_arcs"), Const(0)), Assign(_v("held"), Const(0.0)),
        _loop("k", count - 1, [
            Assign(_v("held"), _v("held") + Index("pulse_change", _v("k"))),
            If(Index("pulse_time", _v("k") + 1).gt(Index("pulse_time", _v("k"))), (
                Assign(Index("levels", _v("n_arcs")), _v("held")),
                Assign(Index("switches", _v("n_arcs")), Index("pulse_time", _v("k") + 1)),
                Assign(_v("n_arcs"), _v("n_arcs") + 1)))]),
        Assign(_v("final_time"), Index("pulse_time", Const(count - 1)))]
    return statements


def _every(terms: Sequence_[Expression]) -> Expression:
    """``terms[0] and terms[1] and ...`` (at least one term)."""
    return functools.reduce(lambda a, b: Binary("and", a, b), terms[1:], terms[0])


def _some(terms: Sequence_[Expression]) -> Expression:
    """``terms[0] or terms[1] or ...`` (at least one term)."""
    return functools.reduce(lambda a, b: Binary("or", a, b), terms[1:], terms[0])


def _valid(names: Sequence_[str]) -> Expression:
    """Every named input finite and positive (false for NaN: comparisons with NaN are)."""
    return _every([_v(name).gt(0.0) & _v(name).lt(1e300) for name in names])


def _within(name: str, low: float, high: float) -> Expression:
    return _v(name).ge(low) & _v(name).le(high)


def planner_module(problem: str, structure: StructureMap, ranges: dict[str, tuple[float, float]],
                   gravity: float, sway_limits: tuple[float, float] = (0.0, 0.0)) -> Module:
    """The generated planner of ``problem`` (``"accel"`` or ``"transfer"``) as a module.

    Parameters
    ----------
    problem : {"accel", "transfer"}
    structure : StructureMap
        The offline map over the declared domain.
    ranges : dict
        Declared domain: ``rope_length`` (m), ``max_speed`` (m/s), ``max_accel`` (m/s^2) and,
        for the transfer, ``distance`` (m); each ``(low, high)``.
    gravity : float
        g (m/s^2) the planner is generated for.
    sway_limits : tuple of float
        For the transfer: the largest initial sway angle (rad) and sway rate (in units of
        the pendulum's frequency: rad times w) in the domain.

    Returns
    -------
    Module
        Ends with ``crane_plan_<problem>_core(inputs, levels, switches, info)`` (``info`` =
        ``[n_arcs, final_time]``) and ``crane_<problem>_setpoint_core``; every other name
        starts with ``crane_<problem>_``.
    """
    prefix = f"crane_{problem}_"
    functions: list[Function] = []
    sizes = sorted({len(s) + s.conditions for s in structure.sequences})
    functions += [_solver(size, prefix) for size in sizes]
    for index, sequence in enumerate(structure.sequences):
        functions += _sequence_functions(index, sequence, prefix)
    width = structure.width
    tables: tuple[Table, ...] = (
        Table(f"{prefix}map_sequence", tuple(float(i) for i in structure.node_sequence),
              integer=True),
        Table(f"{prefix}map_seed", tuple(v for seed in structure.node_seed
                                         for v in (*seed, *[0.0] * (width - len(seed))))))
    tables += (Table(f"{prefix}map_nearest", _nearest(structure), integer=True),)
    functions.append(_core(problem, structure, ranges, gravity, sway_limits, prefix))
    functions.append(_setpoint(prefix))
    return Module(tuple(functions), tables)


def _nearest(structure: StructureMap) -> tuple[float, ...]:
    """Per node and sequence, the nearest node (in grid steps) with that sequence, -1 if
    none, row-major: entry ``node * len(sequences) + sequence``."""
    shape = tuple(len(axis) for axis in structure.axes)
    nodes = np.array(np.unravel_index(np.arange(int(np.prod(shape))), shape), dtype=float).T
    positions = np.vstack([nodes, np.array(structure.extra_positions, dtype=float).reshape(
        -1, len(shape))])
    ids = np.array(structure.node_sequence)
    table: list[float] = []
    for position in nodes:
        distance = np.sum((positions - position) ** 2, axis=1)
        for index in range(len(structure.sequences)):
            mine = np.flatnonzero(ids == index)
            table.append(float(mine[np.argmin(distance[mine])]) if mine.size else -1.0)
    return tuple(table)


def _core(problem: str, structure: StructureMap, ranges: dict[str, tuple[float, float]],
          gravity: float, sway_limits: tuple[float, float], prefix: str) -> Function:
    transfer = problem == "transfer"
    names = (["rope_length", "distance", "max_speed", "max_accel"] if transfer
             else ["rope_length", "max_speed", "max_accel"])
    width = structure.width
    body: list[Statement] = [Assign(_v(name), _at("inputs", i)) for i, name in enumerate(names)]
    initial = ["start_position", "start_speed", "start_sway", "start_rate"]
    if transfer:
        body += [Assign(_v(name), _at("inputs", 4 + i)) for i, name in enumerate(initial)]
    body += [Assign(_at("info", 0), Const(0.0)), Assign(_at("info", 1), Const(0.0)),
             _loop("k", MAX_ARCS, [Assign(Index("levels", _v("k")), Const(0.0)),
                                   Assign(Index("switches", _v("k")), Const(0.0))])]
    valid = _valid(names)
    if transfer:
        valid = _every([valid, *[_fabs(_v(name)).lt(1e300) for name in initial]])
    body.append(If(Unary("not", valid), (Return(Const(4)),)))
    amax, vmax, rope = _v("max_accel"), _v("max_speed"), _v("rope_length")
    body += [Assign(_v("omega"), Unary("sqrt", Const(gravity) / rope)),
             Assign(_v("half_period"), Const(math.pi) / _v("omega"))]
    # the safe plan first (kept unless a certified plan replaces it)
    rise = vmax / amax
    if transfer:
        distance = _v("distance")
        body += [Assign(_v("rise"), _fmin(rise, Unary("sqrt", distance / amax))),
                 Assign(_v("cruise"), distance / (amax * _v("rise")) - _v("rise"))]
        body += _zv_move(_v("rise"), _v("cruise"), _v("half_period"), amax)
    else:
        body += _zv_move(rise, None, _v("half_period"), amax)
    in_domain = _every([_within(name, *ranges[name]) for name in names])
    if transfer:
        in_domain = (in_domain & _v("start_position").equals(0.0)
                     & _v("start_speed").equals(0.0)
                     & _fabs(_v("start_sway")).le(sway_limits[0])
                     & _fabs(_v("start_rate")).le(sway_limits[1] * _v("omega")))
    body.append(If(Unary("not", in_domain), (*_emit_plan(), Return(Const(1)))))
    # the parameter vector of the switching-time functions
    vector: list[Expression]
    if transfer:
        vector = [_v("start_position"), _v("start_speed"), _v("start_sway"), _v("start_rate"),
                  distance, Const(0.0), Const(0.0), Const(0.0), rope, Const(gravity), -amax,
                  amax, -vmax, vmax]
    else:
        vector = [Const(0.0), Const(0.0), Const(0.0), Const(0.0), Const(0.0), vmax, Const(0.0),
                  Const(0.0), rope, Const(gravity), -amax, amax, Const(0.0), vmax]
    body += [Assign(_at("parameters", i), value) for i, value in enumerate(vector)]
    # locate the cell: corners and weights (bilinear in log rho)
    coordinates = [Unary("log", _v("omega") * vmax / amax)]
    if transfer:
        coordinates.append(Unary("log", _v("omega") * _v("omega") * _v("distance") / amax))
    corners: list[tuple[Expression, Expression]] = []   # (node index, weight)
    cell_vars = []
    for d, (axis, value) in enumerate(zip(structure.axes, coordinates, strict=True)):
        cell, frac = f"cell_{d}", f"fraction_{d}"
        cell_vars += [Variable(cell, integer=True), Variable(frac)]
        step = (axis[-1] - axis[0]) / (len(axis) - 1)
        body += [Assign(_v(cell), Const(0)),
                 _loop("k", len(axis) - 1, [If(value.ge(axis[0] + step * _v("k")),
                                               (Assign(_v(cell), _v("k")),))], start=1),
                 Assign(_v(frac), _fmin(_fmax((value - axis[0]) / step - _v(cell), Const(0.0)),
                                        Const(1.0)))]
    if transfer:
        stride = len(structure.axes[1])
        c0, c1, f0, f1 = _v("cell_0"), _v("cell_1"), _v("fraction_0"), _v("fraction_1")
        for di in (0, 1):
            for dj in (0, 1):
                corners.append(((c0 + di) * stride + (c1 + dj),
                                (f0 if di else 1.0 - f0) * (f1 if dj else 1.0 - f1)))
    else:
        c0, f0 = _v("cell_0"), _v("fraction_0")
        corners = [(c0, 1.0 - f0), (c0 + 1, f0)]
    body += [Assign(_v("best"), Const(1e300)),
             Assign(_v("status"), Const(3)), Assign(_v("any_converged"), Const(0))]
    second_pass: list[Statement] = []
    for index, sequence in enumerate(structure.sequences):
        m, n = len(sequence), sequence.conditions
        size = m + n
        present = _some([Index(f"{prefix}map_sequence", node).equals(Const(index))
                         for node, _ in corners])
        seed: list[Statement] = [Assign(_v("total_weight"), Const(0.0)),
                                 _loop("k", size, [Assign(Index("unknowns", _v("k")),
                                                          Const(0.0))])]
        for node, weight in corners:
            mine = Select(Index(f"{prefix}map_sequence", node).equals(Const(index)), weight,
                          Const(0.0))
            seed += [Assign(_v("weight"), mine),
                     Assign(_v("total_weight"), _v("total_weight") + _v("weight")),
                     _loop("k", size, [Assign(Index("unknowns", _v("k")),
                                              Index("unknowns", _v("k")) + _v("weight") * Index(
                                                  f"{prefix}map_seed", node * width + _v("k")))])]
        seed += [If(_v("total_weight").le(0.0), (Assign(_v("total_weight"), Const(1.0)),)),
                 _loop("k", size, [Assign(Index("unknowns", _v("k")),
                                          Index("unknowns", _v("k")) / _v("total_weight"))]),
                 _loop("k", m, [Assign(Index("unknowns", _v("k")),
                                       Index("unknowns", _v("k")) / _v("omega"))])]
        levels = [amax if u > 0 else (-amax if u < 0 else Const(0.0)) for u in sequence.levels]
        accept = [Assign(_v("best"), _v("candidate_time")), Assign(_v("status"), Const(0)),
                  Assign(_v("n_arcs"), Const(m)), Assign(_v("held"), Const(0.0))]
        for arc in range(m):
            accept += [Assign(_v("held"), _v("held") + _at("unknowns", arc)),
                       Assign(_at("levels", arc), levels[arc]),
                       Assign(_at("switches", arc), _v("held"))]
        accept.append(Assign(_v("final_time"), _v("held")))
        solve = [Call(f"{prefix}newton_{index}", (_v("parameters"), _v("unknowns_" + str(size))),
                      _v("outcome"))]
        # the Newton function takes an exactly sized array: copy in and out
        copy_in = _loop("k", size, [Assign(Index(f"unknowns_{size}", _v("k")),
                                           Index("unknowns", _v("k")))])
        copy_out = _loop("k", size, [Assign(Index("unknowns", _v("k")),
                                            Index(f"unknowns_{size}", _v("k")))])
        total: list[Statement] = [Assign(_v("candidate_time"), Const(0.0)),
                 _loop("k", m, [Assign(_v("candidate_time"),
                                       _v("candidate_time") + Index("unknowns", _v("k")))])]
        attempt: list[Statement] = [
            copy_in, *solve, copy_out,
            If(Binary("!=", _v("outcome"), Const(2)), (Assign(_v("any_converged"), Const(1)),)),
            If(_v("outcome").equals(Const(0)), (
                *total, If(_v("candidate_time").lt(_v("best")), tuple(accept))))]
        body.append(If(present, (*seed, *attempt)))
        # a sequence no corner has: seeded from the nearest node that has it (tabulated per
        # node and sequence), tried only when no corner's sequence was certified
        nearest = Index(f"{prefix}map_nearest", corners[0][0] * len(structure.sequences)
                        + index)
        far_seed: list[Statement] = [
            Assign(_v("node"), nearest),
            _loop("k", size, [Assign(Index("unknowns", _v("k")), Index(
                f"{prefix}map_seed", _v("node") * width + _v("k")))]),
            _loop("k", m, [Assign(Index("unknowns", _v("k")),
                                  Index("unknowns", _v("k")) / _v("omega"))])]
        second_pass.append(If(Unary("not", present) & nearest.ge(Const(0)),
                              (*far_seed, *attempt)))
    body.append(If(Binary("!=", _v("status"), Const(0)), tuple(second_pass)))
    body += [If(Binary("!=", _v("status"), Const(0)),
                (Assign(_v("status"), Select(_v("any_converged").equals(Const(1)), Const(3),
                                             Const(2))),)),
             *_emit_plan(), Return(_v("status"))]
    sizes = sorted({len(s) + s.conditions for s in structure.sequences})
    local_vars = [Variable(name) for name in names]
    if transfer:
        local_vars += [Variable(name) for name in initial]
        local_vars += [Variable("rise"), Variable("cruise")]
    local_vars += [Variable("omega"), Variable("half_period"), Variable("held"),
                   Variable("final_time"), Variable("best"), Variable("candidate_time"),
                   Variable("weight"), Variable("total_weight"),
                   Variable("n_arcs", integer=True), Variable("k", integer=True),
                   Variable("row", integer=True), Variable("status", integer=True),
                   Variable("outcome", integer=True), Variable("any_converged", integer=True),
                   Variable("node", integer=True),
                   Variable("parameters", N_PARAMETERS), Variable("unknowns", width),
                   Variable("pulse_time", 8), Variable("pulse_change", 8),
                   *cell_vars, *[Variable(f"unknowns_{size}", size) for size in sizes]]
    return Function(
        f"crane_plan_{problem}_core",
        (Parameter("inputs", 8 if transfer else 3), Parameter("levels", MAX_ARCS, writes=True),
         Parameter("switches", MAX_ARCS, writes=True), Parameter("info", 2, writes=True)),
        tuple(local_vars), tuple(body),
        doc=f"the time-optimal {problem} plan: status, arcs into levels and switches")


def _emit_plan() -> list[Statement]:
    return [Assign(_at("info", 0), Unary("real", _v("n_arcs"))),
            Assign(_at("info", 1), _v("final_time"))]


def _setpoint(prefix: str) -> Function:
    """``crane_setpoint_core(levels, switches, info, time, out)``: the level of the arc that
    holds ``time`` (0 before the start and from the end on)."""
    body: list[Statement] = [
        Assign(_at("value", 0), Const(0.0)),
        If(_v("time").lt(0.0) | _v("time").ge(_at("info", 1)), (Return(Const(0)),)),
        Assign(_v("n_arcs"), Const(0)),
        _loop("k", MAX_ARCS, [If(Index("switches", _v("k")).le(_v("time"))
                                 & _v("k").lt(_v("limit")),
                                 (Assign(_v("n_arcs"), _v("k") + 1),))]),
        Assign(_at("value", 0), Index("levels", _v("n_arcs"))), Return(Const(0))]
    # limit: the plan's arc count as an integer, from info[0]
    prologue: list[Statement] = [Assign(_v("limit"), Const(0)),
                                 _loop("k", MAX_ARCS, [If(_at("info", 0).gt(Unary("real", _v("k"))),
                                                          (Assign(_v("limit"), _v("k") + 1),))])]
    return Function(
        f"{prefix}setpoint_core",
        (Parameter("levels", MAX_ARCS), Parameter("switches", MAX_ARCS), Parameter("info", 2),
         Parameter("time"), Parameter("value", 1, writes=True)),
        (Variable("k", integer=True), Variable("n_arcs", integer=True),
         Variable("limit", integer=True)),
        (*prologue, *body), doc="the planned trolley acceleration (m/s^2) at time (s)")
