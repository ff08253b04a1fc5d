"""Stick ↔ slide switches located as events of the converged planar simulator.

The references are independent of the simulator: the converging fingertips switch when
their velocities meet (t = 1 s, by construction), and the pivot's switch times come from a
fixed-step RK4 integration written here, with the instants solved by hand where one contact
sticks and by the public :func:`planner.quasistatic.solve_instant` (or a Newton solve of the
sliding conditions, should it fail at the brink of the switch) where both slide.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import fsolve

from planner.exceptions import InputError, SolverError
from planner.friction import ContactState, EllipticLimitSurface
from planner.kinematics import planar_grasp_jacobian, rotation_2d
from planner.quasistatic import MotionInstant, solve_instant
from planner.simulate import simulate_planar_motion
from planner.trajectory import ContactSwitch, PlanarTrajectory

STICK, SLIDE = ContactState.STICK.name, ContactState.SLIDE.name

# --- the reproducer: fingertips 1 and 2 converge onto one rigid motion at t = 1 s ---

W, D1, D2, U3 = (
    np.array(v) for v in ([1.5e-3, 0.5e-3], [-2e-3, 1e-3], [1e-3, 2.5e-3], [-1e-3, 2e-3])
)


def converging(t: float) -> np.ndarray:
    return np.array([W + max(1 - t, 0) * D1, W + max(1 - t, 0) * D2, U3])


CONVERGING = dict(
    contacts_body=np.array([[0.015, 0.01], [-0.012, 0.014], [0.0, -0.02]]),
    fingertip_velocity=converging,
    mu=np.full(3, 0.5),
    fn=np.array([2.0, 2.0, 0.3]),
    lam=np.full(3, 4e-3),
    duration=3.0,
    pose=(0.003, -0.002, 0.4),
)


@pytest.fixture(scope="module")
def converged() -> PlanarTrajectory:
    return simulate_planar_motion(**CONVERGING)


def test_converging_fingertips_stick_at_one_second(converged):
    # Before t = 1 s fingertips 1 and 2 move differently (no rigid motion follows both, as
    # neither spins), so both slide; from t = 1 s they move alike and the object follows them.
    # The instant solver counts a slip below 1e-7 of the speed scale as sticking, and these
    # slips fall to zero at about one speed scale per second: the switch is within 1e-6 s.
    assert converged.termination == "end of the motion"
    assert [(sw.contact, sw.from_state, sw.to_state) for sw in converged.switches] == [
        (0, SLIDE, STICK),
        (1, SLIDE, STICK),
    ]
    for sw in converged.switches:
        assert sw.time == pytest.approx(1.0, abs=1e-6)
        assert not sw.support
    # The samples agree: both slide before the switch and stick after it; finger 3 slides.
    before, after = converged.t < 1.0 - 1e-6, converged.t > 1.0 + 1e-6
    assert np.all(converged.states[before][:, :2] == ContactState.SLIDE)
    assert np.all(converged.states[after][:, :2] == ContactState.STICK)
    assert np.all(converged.states[1:, 2] == ContactState.SLIDE)


def test_thesis_mode_reports_the_step_of_the_switch():
    tr = simulate_planar_motion(mode="thesis", dt=1e-2, **CONVERGING)
    assert [(sw.contact, sw.from_state, sw.to_state) for sw in tr.switches] == [
        (0, SLIDE, STICK),
        (1, SLIDE, STICK),
    ]
    for sw in tr.switches:
        # The first Euler sample in the new state: a sample time, within a step of 1 s.
        assert np.min(np.abs(tr.t - sw.time)) == 0.0
        assert abs(sw.time - 1.0) <= 1e-2 + 1e-12


def test_converging_fingertips_euler_converges_at_first_order(converged):
    ref = simulate_planar_motion(rtol=1e-12, **CONVERGING)
    np.testing.assert_allclose(converged.pose[-1], ref.pose[-1], atol=1e-8)
    errors = [
        np.abs(
            simulate_planar_motion(mode="thesis", dt=dt, **CONVERGING).pose[-1] - ref.pose[-1]
        ).max()
        for dt in (4e-3, 2e-3, 1e-3)
    ]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), (errors, ratios)


# --- a pivot: a heavy fingertip at rest, a light one pushing in a turning direction ----------
#
# While finger 0 sticks the object rests and finger 1 slides over it with the full force
# μ f_n along its velocity; finger 0 holds that force and its moment about itself, which
# grows with the push's x component. The push turns at 1 rad/s: along x finger 0 gives way
# (its gauge √(1/4 + 25/4 cos²φ) > 1), near y it holds. Slide → stick → slide.

SPEED, TURN = 2e-3, 1.0
PIVOT_C0 = np.array([[0.0, 0.01], [0.0, -0.01]])
MU, FN, LAM = np.full(2, 0.5), np.array([2.0, 1.0]), np.full(2, 4e-3)
FORCE = MU * FN


def turning(t: float) -> np.ndarray:
    return np.array([[0.0, 0.0], [SPEED * np.cos(TURN * t), SPEED * np.sin(TURN * t)]])


PIVOT = dict(
    contacts_body=PIVOT_C0, fingertip_velocity=turning, mu=MU, fn=FN, lam=LAM, duration=3.0
)


@pytest.fixture(scope="module")
def pivot() -> PlanarTrajectory:
    return simulate_planar_motion(**PIVOT)


def _gauge(w: np.ndarray, i: int) -> float:
    """The elliptic limit surface's gauge of contact i, written out."""
    return float(np.sqrt(w[0] ** 2 + w[1] ** 2 + (w[2] / LAM[i]) ** 2) / FORCE[i])


def _flow(s: np.ndarray, i: int) -> np.ndarray:
    """Contact i's wrench when sliding at s: the flow rule, μ f_n Λ s / |s|_Λ."""
    weights = np.array([1.0, 1.0, LAM[i] ** 2])
    return np.asarray(FORCE[i] * weights * s / np.sqrt(s @ (weights * s)))


def _pivot_instant(
    t: float, y: np.ndarray, guess: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, float]:
    """``(V, slips, g)`` at state ``y = (x, y, θ, c_0, c_1)``: the object twist, the slips
    ``(2, 3)`` and contact 0's indicator ``g`` (its slip over the speed where it slides,
    gauge − 1 where it sticks). Finger 1 always slides (its fingertip moves, the object
    follows finger 0 or slips under it)."""
    R = rotation_2d(y[2])
    u = np.zeros((2, 3))
    u[:, :2] = turning(t) @ R  # world → object frame
    J = planar_grasp_jacobian(y[3:].reshape(2, 2), np.zeros(2))
    J0, J1 = J[:3], J[3:]
    speed = float(np.abs(u[:, :2]).max())

    def held_wrench(V: np.ndarray) -> np.ndarray:  # equilibrium: J0ᵀ w0 + J1ᵀ w1 = 0
        return np.asarray(-np.linalg.solve(J0.T, J1.T @ _flow(u[1] - J1 @ V, 1)))

    # Finger 0 sticking fixes the twist (J0 is invertible); convexity of the dissipation
    # makes that the answer wherever finger 0's wrench lies inside its limit surface.
    V = np.linalg.solve(J0, u[0])
    gauge = _gauge(held_wrench(V), 0)
    if gauge <= 1.0:
        return V, np.vstack([np.zeros(3), u[1] - J1 @ V]), gauge - 1.0
    try:
        instant = MotionInstant(J, u.reshape(-1), EllipticLimitSurface(MU, FN, LAM))
        V = solve_instant(instant, initial_twist=guess).object_twist
    except SolverError:
        # Should the solver fail at the brink of the switch, solve the sliding conditions for
        # (V, κ_0): slip of finger 0 along its flow rule, its wrench on the limit surface.
        scale = np.array([speed, speed, speed / 0.01, speed / FORCE[0]])

        def sliding(x: np.ndarray) -> np.ndarray:
            V, kappa = x[:3] * scale[:3], x[3] * scale[3]
            w0 = held_wrench(V)
            s0 = kappa * w0 * np.array([1.0, 1.0, 1.0 / LAM[0] ** 2])
            return np.r_[(J0 @ V + s0 - u[0]) / scale[:3], _gauge(w0, 0) - 1.0]

        # From the held twist, where the switch is near, with a small slip of finger 0.
        # (Its own step test may call the progress poor once the residual is at rounding,
        # hence full_output: the residual itself is checked.)
        x = fsolve(sliding, np.r_[V / scale[:3], 1e-6], xtol=1e-14, full_output=True)[0]
        assert np.abs(sliding(x)).max() < 1e-12
        assert x[3] > 0  # sliding: the flow rule's multiplier is positive
        V = x[:3] * scale[:3]
    s = u - (J @ V).reshape(2, 3)
    return V, s, float(np.sqrt(s[0, 0] ** 2 + s[0, 1] ** 2 + (LAM[0] * s[0, 2]) ** 2) / speed)


def _pivot_rates(t: float, y: np.ndarray, guess: np.ndarray | None):
    V, s, _ = _pivot_instant(t, y, guess)
    dpose = np.r_[rotation_2d(y[2]) @ V[:2], V[2]]
    return np.r_[dpose, s[:, :2].reshape(-1)], V  # the contacts move at the slip


def _rk4(t: float, y: np.ndarray, h: float, guess: np.ndarray | None):
    k1, V = _pivot_rates(t, y, guess)
    k2, _ = _pivot_rates(t + h / 2, y + h / 2 * k1, V)
    k3, _ = _pivot_rates(t + h / 2, y + h / 2 * k2, V)
    k4, V4 = _pivot_rates(t + h, y + h * k3, V)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), V4


def _pivot_reference(duration: float, h: float) -> tuple[list[float], np.ndarray]:
    """Fixed-step RK4: the switch times [s] of contact 0 (sign changes of its indicator,
    located by bisection on the step's length, the step then restarted at the switch so
    that no step straddles the kink) and the final state."""
    t, y, guess = 0.0, np.r_[0.0, 0.0, 0.0, PIVOT_C0.reshape(-1)], None
    sliding = _pivot_instant(t, y, None)[2] > 0
    times = []
    while t < duration - 1e-12:
        step = min(h, duration - t)
        y1, V1 = _rk4(t, y, step, guess)
        if (_pivot_instant(t + step, y1, V1)[2] > 0) != sliding:
            a, b = 0.0, step
            while b - a > 1e-12:
                mid = 0.5 * (a + b)
                ym = _rk4(t, y, mid, guess)[0]
                a, b = (
                    (mid, b) if (_pivot_instant(t + mid, ym, guess)[2] > 0) == sliding else (a, mid)
                )
            y, guess = _rk4(t, y, b, guess)
            t, sliding = t + b, not sliding
            times.append(t)
            continue
        t, y, guess = t + step, y1, V1
    return times, y


def test_pivot_switch_times_match_a_fixed_step_reference(pivot):
    assert [(sw.contact, sw.from_state, sw.to_state) for sw in pivot.switches] == [
        (0, SLIDE, STICK),
        (0, STICK, SLIDE),
    ]
    coarse, _ = _pivot_reference(3.0, 2e-2)
    times, y_ref = _pivot_reference(3.0, 1e-2)
    # The reference is converged: halving its step moves the switches by far less than 1e-6.
    np.testing.assert_allclose(times, coarse, atol=1e-9)
    # (The simulator at its rtol 1e-10: a global error of about 2e-9 rad.)
    np.testing.assert_allclose(pivot.pose[-1], y_ref[:3], rtol=0, atol=1e-8)
    np.testing.assert_allclose([sw.time for sw in pivot.switches], times, rtol=0, atol=1e-6)


def test_pivot_rests_while_the_heavy_finger_sticks(pivot):
    (t1, t2) = (sw.time for sw in pivot.switches)
    held = (pivot.t > t1 + 1e-6) & (pivot.t < t2 - 1e-6)
    assert held.sum() >= 2
    assert np.all(pivot.states[held, 0] == ContactState.STICK)
    np.testing.assert_allclose(pivot.object_twist[held], 0.0, atol=1e-15)
    # Finger 0's gauge crosses 1 at each switch: inside between them, on the surface outside.
    surfaces = EllipticLimitSurface(MU, FN, LAM)
    gauge = surfaces.gauge(pivot.wrenches)[:, 0]
    assert np.all(gauge[held] < 1.0)
    np.testing.assert_allclose(gauge[(pivot.t < t1) | (pivot.t > t2)], 1.0, atol=1e-9)


def test_thesis_mode_pivot_switches_within_a_few_steps(pivot):
    dt = 1e-3
    tr = simulate_planar_motion(mode="thesis", dt=dt, **PIVOT)
    assert [(sw.contact, sw.from_state, sw.to_state) for sw in tr.switches] == [
        (sw.contact, sw.from_state, sw.to_state) for sw in pivot.switches
    ]
    # Euler's path is off by O(dt), so are its switches; each is reported at a step's end.
    for euler, located in zip(tr.switches, pivot.switches, strict=True):
        assert abs(euler.time - located.time) < 5 * dt


# --- no switch, and the events leave the motion alone ----------------------------------------


def test_a_motion_without_a_switch_reports_none():
    c0 = np.array([[0.0, 0.015], [0.0, -0.015]])
    pushing = simulate_planar_motion(
        contacts_body=c0,
        fingertip_velocity=np.array([[0.003, 0.0], [-0.003, 0.0]]),
        mu=[0.38, 0.38],
        fn=[1.0, 1.0],
        lam=[0.0065, 0.0065],
        duration=3.0,
    )
    assert np.all(pushing.states == ContactState.SLIDE)
    assert pushing.switches == ()
    # Fingertips moving alike (one rigid translation): everything sticks throughout.
    glued = simulate_planar_motion(
        contacts_body=c0,
        fingertip_velocity=np.array([[1e-3, 2e-3], [1e-3, 2e-3]]),
        mu=[0.38, 0.38],
        fn=[1.0, 1.0],
        lam=[0.0065, 0.0065],
        duration=0.5,
    )
    assert np.all(glued.states == ContactState.STICK)
    assert glued.switches == ()


def test_the_events_do_not_change_the_motion(pivot):
    off = simulate_planar_motion(switch_events=False, **PIVOT)
    assert off.switches == ()
    np.testing.assert_array_equal(off.t, pivot.t)
    np.testing.assert_allclose(off.pose[-1], pivot.pose[-1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(off.contacts_body[-1], pivot.contacts_body[-1], rtol=0, atol=1e-10)


def test_the_tables_switches_are_marked():
    # The pivot with the table in finger 0's role: one light finger pushes in a turning
    # direction; the table (μ F = 1 N, λ = 2R/3 = 4 mm) holds the object, then gives way.
    tr = simulate_planar_motion(
        contacts_body=np.array([[0.0, -0.02]]),
        fingertip_velocity=lambda t: turning(t)[1:],
        mu=[0.5],
        fn=[1.0],
        lam=[4e-3],
        duration=3.0,
        support=(0.5, 2.0, 6e-3),
    )
    assert [(sw.contact, sw.support, sw.from_state, sw.to_state) for sw in tr.switches] == [
        (1, True, SLIDE, STICK),
        (1, True, STICK, SLIDE),
    ]
    t1, t2 = (sw.time for sw in tr.switches)
    still = np.linalg.norm(tr.support_slip, axis=1) == 0.0
    assert np.all(still[(tr.t > t1 + 1e-6) & (tr.t < t2 - 1e-6)])
    assert not np.any(still[(tr.t < t1 - 1e-6) | (tr.t > t2 + 1e-6)])


# --- records and files -----------------------------------------------------------------------


def test_switches_survive_the_json_file(tmp_path, pivot):
    back = PlanarTrajectory.from_json(pivot.to_json(tmp_path / "pivot.json"))
    assert back.switches == pivot.switches
    # A file written before switches were recorded still loads, with none.
    doc = json.loads((tmp_path / "pivot.json").read_text())
    del doc["switches"]
    (tmp_path / "old.json").write_text(json.dumps(doc))
    assert PlanarTrajectory.from_json(tmp_path / "old.json").switches == ()


@pytest.mark.parametrize(
    ("record", "field"),
    [
        ({"time": 1.0, "contact": 0, "from": "STICK", "to": "SLIP"}, "to_state"),
        ({"time": 1.0, "contact": 0, "from": "STICK"}, "switches[0]"),
        ({"time": 1.0, "contact": 5, "from": "STICK", "to": "SLIDE"}, "switches[0].contact"),
        ({"time": "1", "contact": 0, "from": "STICK", "to": "SLIDE"}, "time"),
        ({"time": 1.0, "contact": 0, "from": "STICK", "to": "SLIDE", "x": 1}, "switches[0]"),
    ],
)
def test_a_bad_switch_record_is_refused_by_name(tmp_path, pivot, record, field):
    doc = json.loads(pivot.to_json(tmp_path / "pivot.json").read_text())
    doc["switches"] = [record]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(InputError) as info:
        PlanarTrajectory.from_json(tmp_path / "bad.json")
    assert info.value.argument.endswith(field)


def test_switches_as_csv(tmp_path, pivot):
    path = pivot.switches_to_csv(tmp_path / "switches.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "t_s,contact,from_state,to_state,support"
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    np.testing.assert_array_equal(rows[:, 0], [sw.time for sw in pivot.switches])
    np.testing.assert_array_equal(rows[:, 1:], [[0, 1, 0, 0], [0, 0, 1, 0]])


def test_a_switch_record_checks_itself():
    with pytest.raises(InputError, match="from_state"):
        ContactSwitch(1.0, 0, "SLIP", "STICK")
    with pytest.raises(InputError, match="to_state"):
        ContactSwitch(1.0, 0, "STICK", "STICK")
    with pytest.raises(InputError, match="contact"):
        ContactSwitch(1.0, -1, "STICK", "SLIDE")
    with pytest.raises(InputError, match="time"):
        ContactSwitch(float("nan"), 0, "STICK", "SLIDE")
