"""The spherical 3D crane against independent derivations and against the small-angle model (16)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from crane_ocp.errors import InvalidParameterError
from crane_ocp.models import custom_model, overhead_crane, spherical_crane
from crane_ocp.simulate import PiecewiseConstant, simulate

SPHERICAL = spherical_crane()
SMALL = overhead_crane()


def _flat(value) -> np.ndarray:
    return np.asarray(value, dtype=float).ravel()


def _random_states(rng: np.random.Generator, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for _ in range(count):
        x = rng.normal(size=10)
        x[4] = rng.uniform(1.0, 30.0)
        x[6] = rng.uniform(-1.3, 1.3)
        x[8] = rng.uniform(-1.3, 1.3)
        out.append((x, rng.uniform(-10, 10, size=3)))
    return out


def _load_position(x: ca.SX) -> ca.SX:
    """Load position from the documented angle convention (not the model's expressions)."""
    l, tx, ty = x[4], x[6], x[8]
    return ca.vertcat(x[0] + l * ca.sin(tx) * ca.cos(ty), x[2] + l * ca.sin(ty),
                      -l * ca.cos(tx) * ca.cos(ty))


def test_same_inputs_parameters_and_drives_as_the_small_angle_model():
    assert SPHERICAL.input_names == SMALL.input_names
    assert SPHERICAL.parameter_names == SMALL.parameter_names
    assert [q.default for q in SPHERICAL.parameters] == [q.default for q in SMALL.parameters]
    assert SPHERICAL.state_names[:6] == SMALL.state_names[:6]
    p = SMALL.parameter_values()
    for x, u in _random_states(np.random.default_rng(0), 50):
        np.testing.assert_array_equal(SPHERICAL.evaluate(x, u, p)[:6], SMALL.evaluate(x, u, p)[:6])


def test_rope_force_is_along_the_rope_newton():
    """(P'' + g e_z) must be parallel to the rope: the only force besides gravity."""
    x, u, p = SPHERICAL.x, SPHERICAL.u, SPHERICAL.p
    position = _load_position(x)
    velocity = ca.jtimes(position, x, SPHERICAL.rhs)
    acceleration = ca.jtimes(velocity, x, SPHERICAL.rhs)  # rhs depends on u only as a constant
    rope = position - ca.vertcat(x[0], x[2], 0)
    force = acceleration + ca.vertcat(0, 0, p[9])
    check = ca.Function("c", [x, u, p], [ca.cross(force, rope), ca.norm_2(force) * x[4]])
    p0 = SPHERICAL.parameter_values()
    for state, voltage in _random_states(np.random.default_rng(1), 300):
        cross, scale = check(state, voltage, p0)
        assert float(ca.norm_2(cross)) <= 1e-12 * float(scale)


def test_equations_of_motion_match_euler_lagrange():
    """Euler-Lagrange equations derived here by CasADi from L = |P'|^2/2 - g P_z."""
    q = ca.SX.sym("q", 5)  # x, y, l, theta_x, theta_y
    dq = ca.SX.sym("dq", 5)
    ddq_drive = ca.SX.sym("a", 3)  # prescribed x'', y'', l''
    g = ca.SX.sym("g")
    position = ca.vertcat(q[0] + q[2] * ca.sin(q[3]) * ca.cos(q[4]), q[1] + q[2] * ca.sin(q[4]),
                          -q[2] * ca.cos(q[3]) * ca.cos(q[4]))
    velocity = ca.jtimes(position, q, dq)
    lagrangian = 0.5 * ca.dot(velocity, velocity) - g * position[2]
    momentum = ca.gradient(lagrangian, dq)[3:]
    mass = ca.jacobian(momentum, dq)
    residual_without_angles = (
        mass[:, :3] @ ddq_drive + ca.jacobian(momentum, q) @ dq - ca.gradient(lagrangian, q)[3:])
    angles_dd = -ca.solve(mass[:, 3:], residual_without_angles)
    euler_lagrange = ca.Function("el", [q, dq, ddq_drive, g], [angles_dd])
    p0 = SPHERICAL.parameter_values()
    for state, voltage in _random_states(np.random.default_rng(2), 200):
        xdot = SPHERICAL.evaluate(state, voltage, p0)
        expected = _flat(euler_lagrange(state[[0, 2, 4, 6, 8]], state[[1, 3, 5, 7, 9]],
                                        xdot[[1, 3, 5]], p0[9]))
        np.testing.assert_allclose(xdot[[7, 9]], expected, rtol=1e-10, atol=1e-10)


def test_expressions_are_consistent():
    x, u, p = SPHERICAL.x, SPHERICAL.u, SPHERICAL.p
    names = ["load_x", "load_y", "load_z", "load_x_speed", "load_y_speed", "swing_x",
             "swing_y", "swing_angle"]
    f = ca.Function("e", [x, u, p], [SPHERICAL.symbol(n) for n in names])
    position = _load_position(x)
    velocity = ca.Function("v", [x, u, p], [ca.jtimes(position, x, SPHERICAL.rhs)])
    p0 = SPHERICAL.parameter_values()
    for state, voltage in _random_states(np.random.default_rng(3), 100):
        values = [float(v) for v in f(state, voltage, p0)]
        offset = np.array([values[0] - state[0], values[1] - state[2], values[2]])
        assert np.linalg.norm(offset) == pytest.approx(state[4], rel=1e-13)
        speed = _flat(velocity(state, voltage, p0))
        assert values[3:5] == pytest.approx(speed[:2], rel=1e-12, abs=1e-12)
        assert values[5] == pytest.approx(np.arcsin(offset[0] / state[4]), abs=1e-12)
        assert values[6] == pytest.approx(np.arcsin(offset[1] / state[4]), abs=1e-12)
        horizontal = np.hypot(offset[0], offset[1])
        assert values[7] == pytest.approx(np.arctan2(horizontal, -offset[2]), abs=1e-12)


def _energy_and_angular_momentum(trajectory) -> tuple[np.ndarray, np.ndarray]:
    x = SPHERICAL.x
    position = _load_position(x)
    velocity = ca.jtimes(position, x, SPHERICAL.rhs)
    relative = position - ca.vertcat(x[0], x[2], 0)
    relative_velocity = velocity - ca.vertcat(x[1], x[3], 0)
    g = SPHERICAL.p[9]
    energy = 0.5 * ca.dot(relative_velocity, relative_velocity) + g * relative[2]
    spin = ca.cross(relative, relative_velocity)[2]
    f = SPHERICAL.function(ca.vertcat(energy, spin))
    nt = trajectory.time.size
    out = np.asarray(f(trajectory.states, trajectory.inputs,
                       np.repeat(trajectory.parameters[:, None], nt, axis=1)), dtype=float)
    return out[0], out[1]


@pytest.mark.parametrize("trolley_speed", [0.0, 1.5])
def test_energy_and_vertical_angular_momentum_are_conserved(trolley_speed):
    """Drives off at fixed rope (or the trolley held at constant speed: an inertial frame)."""
    p = SPHERICAL.parameter_values()
    hold = trolley_speed / (p[0] * p[1])  # voltage that keeps x'' = 0 exactly
    state = [0.0, trolley_speed, 0.0, 0.0, 8.0, 0.0, 0.9, 0.2, -0.4, 0.6]  # large, 3D swing
    trajectory = simulate(SPHERICAL, PiecewiseConstant([20.0], [[hold], [0.0], [0.0]]), state, p,
                          points_per_arc=2001)
    energy, spin = _energy_and_angular_momentum(trajectory)
    scale = p[9] * 8.0
    assert np.max(np.abs(energy - energy[0])) <= 1e-8 * scale
    assert np.max(np.abs(spin - spin[0])) <= 1e-8 * 8.0 * np.sqrt(scale)
    assert np.ptp(trajectory.state("swing_angle_x")) > 1.0  # the swing really is large


def _load_difference(other, epsilon: float, hoist: list[float], rope_speed: float) -> float:
    """Largest horizontal load distance, spherical against ``other``, voltages scaled by eps."""
    profile = PiecewiseConstant(
        [2.0, 2.0, 6.0], [[epsilon, -epsilon, 0.0], [0.7 * epsilon, 0.3 * epsilon, -0.5 * epsilon],
                          hoist])
    state = [0, 0, 0, 0, 10.0, rope_speed, 0, 0, 0, 0]
    p = SMALL.parameter_values()
    a = simulate(other, profile, state, p, points_per_arc=200)
    b = simulate(SPHERICAL, profile, state, p, points_per_arc=200)
    return float(np.max(np.hypot(a.state("load_x") - b.expression("load_x"),
                                 a.state("load_y") - b.expression("load_y"))))


def _corrected_small_angle_model():
    """(16) with the term of assumption 3 restored: X'' = -(g - l'') (X - x) / l."""

    def f(x, u, p):
        rhs = SMALL.dynamics(x, u, p)
        ddl = rhs[5]
        return ca.vertcat(rhs[:7], -(p[9] - ddl) * (x[6] - x[0]) / x[4], rhs[8],
                          -(p[9] - ddl) * (x[8] - x[2]) / x[4])

    return custom_model("overhead_crane_corrected", SMALL.states, SMALL.inputs, f, SMALL.parameters)


@pytest.mark.parametrize(
    "hoist, rope_speed",
    [([0.0, 0.0, 0.0], 0.0),  # fixed rope
     ([2.0, 2.0, 2.0], 0.2)],  # lowering at the constant speed of 2 V: l'' = 0
)
def test_small_swings_agree_to_third_order(hoist, rope_speed):
    """With l'' = 0 the two models differ only by terms cubic in the swing amplitude."""
    differences = [_load_difference(SMALL, eps, hoist, rope_speed) for eps in (2.0, 1.0, 0.5)]
    assert differences[0] / differences[1] == pytest.approx(8.0, rel=0.05)
    assert differences[1] / differences[2] == pytest.approx(8.0, rel=0.02)
    # a stated bound: at 1 V (swing about 4 degrees) the load positions agree within 5 mm
    assert differences[1] < 5e-3


def test_hoist_acceleration_is_a_first_order_difference_assumption_3():
    """With l'' != 0 the paper's (7)-(8) differ at first order; restoring l'' makes it cubic."""
    hoist = [3.0, -3.0, 0.0]
    paper = [_load_difference(SMALL, eps, hoist, 0.0) for eps in (1.0, 0.5)]
    assert paper[0] / paper[1] == pytest.approx(2.0, rel=0.1)
    corrected_model = _corrected_small_angle_model()
    corrected = [_load_difference(corrected_model, eps, hoist, 0.0) for eps in (1.0, 0.5)]
    assert corrected[0] / corrected[1] == pytest.approx(8.0, rel=0.05)
    assert corrected[1] < 0.05 * paper[1]


def test_invalid_parameters_are_rejected_by_name():
    for name, value in (("trolley_time_constant", 0.0), ("girder_radius", -0.3),
                        ("hoist_gain", float("nan")), ("gravity", 0.0)):
        with pytest.raises(InvalidParameterError, match=name):
            SPHERICAL.parameter_values(**{name: value})
