"""The interface every transcription method implements.

A :class:`Method` turns the dynamics of a :class:`~crane_ocp.problem.Problem` into NLP blocks;
:class:`~crane_ocp.transcription.nlp.TranscribedProblem` (:mod:`.nlp`) does everything else
once, for every method: the decision variables it shares (stage durations, node states,
inputs), bounds, path, final and duration-sum constraints, costs, the initial guess, the
assembled derivatives, and reading a :class:`~crane_ocp.solution.Solution` back by name (never
by offset). A backend solves that NLP: IPOPT (:mod:`.ipopt`) or Fatrop on a stage-wise
reordering (:mod:`.fatrop`, with IPOPT as its fallback).

The NLP is built in MX from one interval function per stage mapped across the stage's
intervals (``casadi.Function.map``), so building it costs about the same at N = 50 and at
N = 400, and the derivatives IPOPT needs are themselves mapped SX functions. Model parameters
are NLP parameters and every bound is a solver argument: one built problem is solved many
times with new parameters, bounds and warm starts without rebuilding.

Writing a new method is one new module: subclass :class:`Method` and implement
:meth:`Method.interval` (and, for methods with variables of their own,
:meth:`Method.extra_size`, :meth:`Method.extra_guess` and :meth:`Method.extra_bounds`).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.problem import Problem

__all__ = ["Method", "Layout", "IntervalModel"]


@dataclass(frozen=True, eq=False)
class Layout:
    """Where each stage's nodes and intervals sit on the time grid.

    Attributes
    ----------
    n_stages : int
    interval_stage : numpy.ndarray, shape (K,)
        Stage index of every interval.
    stage_first_interval : numpy.ndarray, shape (S + 1,)
        First interval of every stage, and K.
    n_intervals, n_nodes : int
        K and K + 1.
    """

    n_stages: int
    interval_stage: np.ndarray
    stage_first_interval: np.ndarray
    n_intervals: int
    n_nodes: int

    @classmethod
    def of(cls, problem: Problem) -> Layout:
        """The layout of ``problem``'s stages and intervals.

        Parameters
        ----------
        problem : Problem
            The problem to lay out.

        Returns
        -------
        Layout
        """
        intervals = np.array([s.intervals for s in problem.stages])
        first = np.concatenate([[0], np.cumsum(intervals)]).astype(int)
        return cls(len(problem.stages), np.repeat(np.arange(len(problem.stages)), intervals),
                   first, int(first[-1]), int(first[-1]) + 1)

    def span(self, stage: int) -> tuple[int, int]:
        """``(first interval, one past the last interval)`` of ``stage``.

        Parameters
        ----------
        stage : int
            Index of the stage.
        """
        return int(self.stage_first_interval[stage]), int(self.stage_first_interval[stage + 1])


@dataclass(eq=False)
class IntervalModel:
    """One interval of a stage in local symbols (all SX, or all MX for black-box
    integrators), as a method sees it.

    Attributes
    ----------
    x0, x1 : casadi.SX or casadi.MX, shape (nx, 1)
        States at the interval's start and end node.
    u : shape (nu * input_columns, 1)
        The interval's input variables (``input_columns`` columns of ``nu`` stacked).
    e : shape (n_extra, 1)
        The method's own variables of the interval (collocation states); may be empty.
    t0, h : scalar
        Start time and length of the interval (s).
    p : shape (np, 1)
        Model parameters.
    data : shape (n_data, 1)
        Per-stage data the method computes once per stage (:meth:`Method.stage_data`, e.g.
        transition matrices); the NLP treats it as given when it forms second derivatives.
    end_state : shape (nx, 1)
        Where the interval ends according to the method (the NLP imposes ``end_state = x1``).
    equalities : shape (n_eq, 1)
        The method's own equalities ``= 0`` (collocation equations); may be empty.
    running_cost : scalar
        Integral of the running cost over the interval.
    samples : dict of str to list of (x, u, t, bool)
        For each ``enforce`` mode of :class:`~crane_ocp.problem.PathConstraint`, the points
        at which a path constraint is imposed: state (nx, 1), input (nu, 1), time, and whether
        the point counts on the stage's last interval only (the stage's end node).
    """

    x0: Any
    x1: Any
    u: Any
    e: Any
    t0: Any
    h: Any
    p: Any
    data: Any
    end_state: Any
    equalities: Any
    running_cost: Any
    samples: dict[str, list[tuple[Any, Any, Any, bool]]]

    def inputs(self) -> list[Any]:
        """The local symbols in the order of the interval function's inputs."""
        return [self.x0, self.x1, self.u, self.e, self.t0, self.h, self.p, self.data]


class Method(abc.ABC):
    """A transcription method (rockit's ``MultipleShooting``/``DirectCollocation`` model).

    Subclasses are frozen dataclasses of their options. A method describes one interval of a
    stage (:meth:`interval`); :class:`~crane_ocp.transcription.nlp.TranscribedProblem` maps
    that description across the stage's intervals, adds everything else, and assembles exact
    second derivatives interval by interval.
    """

    #: Short name for reports and JSON.
    name: str = "method"
    #: Name of the method's own variable block (:meth:`TranscribedProblem.variables`).
    extra_name: str = "extra"

    def input_columns(self) -> int:
        """Input variables per interval and input: 1 for piecewise-constant inputs, the number
        of interpolation points for piecewise-polynomial ones."""
        return 1

    def extra_size(self, problem: Problem) -> int:
        """Number of the method's own variables per interval (0 for multiple shooting).

        Parameters
        ----------
        problem : Problem
            The problem to transcribe.
        """
        return 0

    @abc.abstractmethod
    def interval(self, problem: Problem, stage: int, lagrange: ca.SX | None) -> IntervalModel:
        """One interval of ``stage`` in local symbols.

        Parameters
        ----------
        problem : Problem
        stage : int
        lagrange : casadi.SX or None
            The stage's running cost ``L(t, x, u, p)`` (inputs that follow a law already
            substituted), or None.

        Returns
        -------
        IntervalModel
        """

    def stage_data(self, problem: Problem, stage: int, h: ca.MX, p: ca.MX) -> ca.MX:
        """Data the interval needs, computed once per stage from the interval length ``h``
        (s) and the parameters (an MX column, empty by default).

        Parameters
        ----------
        problem : Problem
        stage : int
        h : casadi.MX
        p : casadi.MX

        Returns
        -------
        casadi.MX
        """
        return ca.MX(0, 1)

    def build_choices(self, problem: Problem) -> tuple[Any, ...]:
        """What a build of ``problem`` chooses from its *values* rather than its structure
        (e.g. the squarings of exact propagation, chosen from the parameters and the expected
        interval length); ``()`` by default.

        Two problems of one :func:`structure_key` with equal build choices build the same NLP,
        so a built problem is reused for another one only when these agree
        (:meth:`TranscribedProblem.reusable_for`): no answer then depends on which problem
        happened to be built first.

        Parameters
        ----------
        problem : Problem

        Returns
        -------
        tuple
            Hashable values.
        """
        return ()

    def extra_guess(self, problem: Problem, layout: Layout, durations: np.ndarray,
                    states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Initial values of the method's own variables, shape ``(n_extra, K)``.

        Parameters
        ----------
        problem : Problem
        layout : Layout
        durations : numpy.ndarray, shape (S,)
        states : numpy.ndarray, shape (nx, K + 1)
        inputs : numpy.ndarray, shape (nu, K)

        Returns
        -------
        numpy.ndarray
        """
        return np.zeros((self.extra_size(problem), layout.n_intervals))

    def extra_bounds(self, problem: Problem,
                     layout: Layout) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the method's own variables, each of shape ``(n_extra, K)``.

        Parameters
        ----------
        problem : Problem
        layout : Layout

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
        """
        shape = (self.extra_size(problem), layout.n_intervals)
        return np.full(shape, -np.inf), np.full(shape, np.inf)

    def extra_scales(self, problem: Problem, state_scales: np.ndarray) -> np.ndarray:
        """Nominal magnitudes of the method's own variables of one interval, shape
        ``(n_extra,)`` (:attr:`SolverOptions.scaling`); ones by default.

        Parameters
        ----------
        problem : Problem
        state_scales : numpy.ndarray, shape (nx,)
            The states' nominal magnitudes.

        Returns
        -------
        numpy.ndarray
        """
        return np.ones(self.extra_size(problem))

    def input_points(self) -> tuple[float, ...] | None:
        """Interpolation points (normalised time) of piecewise-polynomial inputs, or None
        for piecewise-constant inputs."""
        return None

    def input_average_weights(self) -> np.ndarray:
        """Weights giving an interval's mean input from its input columns."""
        return np.ones(1)

