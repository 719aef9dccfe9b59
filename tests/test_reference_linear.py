"""Linear forced response of the potential-flow reference (reference.linear)."""
import json
import math

import numpy as np
import pytest

from reference.linear import LinearTank, run_case
from slosh.case import case_from_dict, load_case
from slosh.errors import CaseError
from slosh.motion import TankMotion
from slosh.results import load_run

G, L, H, DEPTH = 9.81, 1.0, 1.0, 0.5
K1 = math.pi / L
W1 = math.sqrt(G * K1 * math.tanh(K1 * DEPTH))      # Faltinsen (1978)
T1 = 2 * math.pi / W1


def make_case(motion, duration=20.0, interval=0.005, dimension=2, width=0.1, **extra):
    data = {"name": "t", "tank": {"length": L, "height": H, "width": width, "dimension": dimension},
            "liquid": {"depth": DEPTH, "gravity": G}, "motion": motion,
            "run": {"duration": duration, "probe_interval": interval},
            "gauges": [{"name": "left", "x": 0.01}, {"name": "right", "x": 0.99}],
            "probes": [{"name": "wall", "x": 0.0, "y": 0.1}]}
    data.update(extra)
    return case_from_dict(data)


def solve(case, n_modes=100, damping=0.0, substeps=4):
    model = LinearTank(case, n_modes=n_modes, damping=damping)
    dt = case.run.probe_interval or 1e-3
    times = np.arange(int(round(case.run.duration / dt)) + 1) * dt
    return model, times, model.solve(times, substeps=substeps)


def fit(t, signal, omegas):
    """Least-squares amplitudes of sin and cos at each frequency."""
    basis = np.column_stack([f(w * t) for w in omegas for f in (np.sin, np.cos)])
    return np.linalg.lstsq(basis, signal, rcond=None)[0].reshape(-1, 2)


def test_surge_far_from_resonance_steady_amplitude():
    """x = A sin(omega t), omega = omega_1 / 2, from rest and undamped: each mode is
    exactly a sin(omega t) + (free oscillation at omega_n), with the steady part
    a_n = lambda_n S_n A omega^2 / (omega_n^2 - omega^2), S_n = -4 / (L k_n^2)."""
    amp = 1e-3
    case = make_case({"kind": "surge", "amplitude": amp, "period_ratio": 2.0})
    omega = 2 * math.pi / case.motion.period
    model, t, sol = solve(case)
    ax = model.axes[0]
    lam, S, om = ax["lam"], ax["S"], ax["omega"]
    single = lam[0] * S[0] * amp * omega ** 2 / (W1 ** 2 - omega ** 2)
    c = fit(t, sol["x"]["a"][:, 0], [omega, W1])
    # 1e-5: exact propagation with forcing linear over 1.25 ms steps, (omega dt)^2 ~ 1e-5
    # (measured 3.7e-6)
    assert c[0, 0] == pytest.approx(single, rel=1e-5) and abs(c[0, 1]) < 1e-5 * abs(single)
    # at the wall gauge every odd mode adds its own steady part (mode 3 about 9 % here)
    x0 = np.array([0.0])
    wall = model.eta(sol, x0)[:, 0]
    odd = np.arange(0, 99, 2)
    steady = np.sum(lam[odd] * S[odd] * amp * omega ** 2 / (om[odd] ** 2 - omega ** 2))
    # modes beyond the 100 kept respond quasi-statically, a_n = S_n A omega^2 / g; their
    # sum at x = 0 is (A omega^2 / g)(-L/2 - sum_{n<=100} S_n), since sum_all S_n = -L/2
    steady += amp * omega ** 2 / G * (-L / 2 - np.sum(S))
    cw = fit(t, wall, np.concatenate([[omega], om[odd]]))
    # 3e-5: the fit separates 51 frequencies over 20 s and the quasi-static tail is exact
    # to (omega / omega_101)^2 = 2e-3 of itself (3e-3 of the total); measured 8e-6.
    # Without the mode-acceleration correction in eta the error would be 3e-3.
    assert cw[0, 0] == pytest.approx(steady, rel=3e-5)
    # the single-mode estimate is 16 % low at the wall here (mode 3 adds 9 %, mode 5 3 %, ...)
    assert abs(single) < abs(steady) < 1.2 * abs(single)
    # sign: eta(0) follows s'' = -A omega^2 sin(omega t): the left wall rises while the
    # tank accelerates to +x
    assert steady < 0 and single < 0


def test_damped_steady_amplitude():
    amp, zeta = 1e-3, 0.1
    case = make_case({"kind": "surge", "amplitude": amp, "period_ratio": 1.25}, duration=30.0)
    omega = 2 * math.pi / case.motion.period
    model, t, sol = solve(case, n_modes=10, damping=zeta)
    ax = model.axes[0]
    late = t > 20.0   # the transient has decayed by exp(-zeta omega_1 20 s) = 2e-5
    c = fit(t[late], sol["x"]["a"][late, 0], [omega])
    expected = ax["lam"][0] * abs(ax["S"][0]) * amp * omega ** 2 / math.hypot(W1 ** 2 - omega ** 2, 2 * zeta * W1 * omega)
    # 1e-3: the decayed transient (2e-5) and the integration; measured 1.4e-6
    assert math.hypot(*c[0]) == pytest.approx(expected, rel=1e-3)


def test_ramp_suppresses_the_free_transient():
    amp = 1e-3
    sharp = solve(make_case({"kind": "surge", "amplitude": amp, "period_ratio": 2.0}))
    ramped = solve(make_case({"kind": "surge", "amplitude": amp, "period_ratio": 2.0, "ramp": 4.0}))
    omega = 2 * math.pi / (2 * T1)
    free = []
    for _, t, sol in (sharp, ramped):
        late = t > 4 * 2 * T1 + 0.1
        c = fit(t[late], sol["x"]["a"][late, 0], [omega, W1])
        free.append(math.hypot(*c[1]) / math.hypot(*c[0]))
    assert free[0] > 0.3    # from rest, x = A sin(omega t) starts with a velocity jump
    assert free[1] < 0.1 * free[0]   # a four-period ramp is close to adiabatic


def test_free_response_after_forcing_stops(tmp_path):
    """A smooth surge pulse of one natural period, then rest: the wall gauge oscillates
    at T1 (the issue asks for 0.5 %)."""
    tf, amp = T1, 0.005
    t = np.arange(0.0, 12.0 + 1e-9, 0.01)
    s = np.where(t < tf, amp * 0.5 * (1 - np.cos(2 * np.pi * t / tf)), 0.0)
    table = tmp_path / "pulse.csv"
    table.write_text("t,surge\n" + "\n".join(f"{a:.4f},{b:.9g}" for a, b in zip(t, s)) + "\n")
    case = make_case({"kind": "table", "file": str(table)}, duration=12.0, interval=0.002)
    run_case(case, tmp_path / "run")
    run = load_run(tmp_path / "run")
    tt, eta = run.gauge_t, run.gauges["left"] - DEPTH
    after = tt > tf + 0.5
    tt, eta = tt[after], eta[after]
    up = np.nonzero((eta[:-1] < 0) & (eta[1:] >= 0))[0]
    crossings = tt[up] - eta[up] * (tt[up + 1] - tt[up]) / (eta[up + 1] - eta[up])
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert len(crossings) >= 6
    # 5e-3 is the bound; measured 1.4e-3: the odd higher modes the pulse also
    # excites shift the zero crossings of the wall gauge a little
    assert abs(period / T1 - 1) < 5e-3


def test_free_sloshing_case_is_a_standing_wave(tmp_path):
    """Initial surface a cos(pi x / L), no motion: eta = a cos(k x) cos(omega_1 t) and
    p = rho g (h - y) + rho g a cos(k x) cos(omega_1 t) cosh(k y) / cosh(k h)."""
    case = load_case("free-sloshing")
    manifest = run_case(case, tmp_path)
    run = load_run(tmp_path)
    L_, h, a, rho, g = case.tank.length, case.depth, case.initial.amplitude, case.liquid.density, case.liquid.gravity
    k = math.pi / L_
    w = math.sqrt(g * k * math.tanh(k * h))
    t = run.probe_t
    assert np.allclose(np.diff(t), 1e-3)  # probe_interval = 0: sampled every millisecond
    x, y = case.probes[0].x, case.probes[0].y
    p = rho * g * (h - y) + rho * g * a * np.cos(k * x) * np.cos(w * t) * math.cosh(k * y) / math.cosh(k * h)
    # 1e-6 of the dynamic part: the exact propagator, and 9 digits in the CSV
    assert np.max(np.abs(run.probes["left_bottom"] - p)) < 1e-6 * rho * g * a
    gx = case.gauges[0].x
    assert np.max(np.abs(run.gauges["left"] - (h + a * np.cos(k * gx) * np.cos(w * t)))) < 1e-8
    assert manifest["natural_periods_s"][0] == pytest.approx(0.8680, abs=1e-4)  # the case description


def test_hydrostatic_case():
    case = load_case("hydrostatic")
    model, t, sol = solve(case, n_modes=20, substeps=1)
    p = model.pressure(sol, np.array([0.2, 0.0]), np.array([0.0, 0.05]))
    assert np.allclose(p, [1000 * 9.81 * 0.1, 1000 * 9.81 * 0.05], rtol=1e-12)
    assert np.all(model.eta(sol, np.array([0.2])) == 0)


def test_surface_pressure_equals_rho_g_eta():
    """The Bernoulli constant: on y = h the linear pressure is rho g eta (combined surge and roll)."""
    case = make_case({"kind": "combined", "pivot": [0.3, 0.2], "components": [
        {"kind": "surge", "amplitude": 0.002, "period_ratio": 0.8},
        {"kind": "roll", "amplitude": 0.004, "period_ratio": 1.3, "phase": 0.5}]}, duration=6.0)
    model, t, sol = solve(case, n_modes=60)
    x = np.linspace(0.0, L, 9)
    eta = model.eta(sol, x)
    p = model.pressure(sol, x, np.full(9, DEPTH))
    wet = DEPTH <= DEPTH + eta   # the model's own criterion
    # 1e-9 of rho g |eta|max: algebraic identity up to the Psi series (tail < 1e-7 h^2)
    assert np.max(np.abs(p[wet] - 1000 * G * eta[wet])) < 1e-9 * 1000 * G * np.max(np.abs(eta)) + 1e-6
    assert np.all(p[~wet] == 0)  # above the linear surface: dry


@pytest.mark.parametrize("kind, amp", [("surge", 0.01), ("roll", 0.01)])
def test_slow_motion_is_quasi_static(kind, amp):
    """Far below omega_1 the surface is the static one: level in the inertial frame
    (roll, checked through slosh.motion.TankMotion) or tilted by -s''/g (surge), and the
    pressure hydrostatic below it."""
    # a three-period ramp: an abrupt start would leave an undamped free oscillation of
    # about A omega / omega_1 behind, as large as the quasi-static tilt itself; the ramp's
    # jerk jump at its end leaves about 3 omega / (8 n^2 omega_1) = 0.2 % (measured 3 %
    # with n = 1 period)
    case = make_case({"kind": kind, "amplitude": amp, "period_ratio": 25.0, "ramp": 3.0},
                     duration=3.5 * 25 * T1, interval=0.05)
    model, t, sol = solve(case, n_modes=60, substeps=2)
    x = np.array([0.0, L])
    eta = model.eta(sol, x)
    motion = TankMotion(case)
    quarter = np.argmin(np.abs(t - 25 * T1 * 3.25))   # an extreme of the motion
    ti = t[quarter]
    if kind == "roll":
        pts = motion.to_inertial(np.column_stack([x, DEPTH + eta[quarter]]), ti)
        tilt = amp * L
        # (omega / omega_1)^2 = 1.6e-3 dynamic and theta^2 geometric: 2 % of the tilt;
        # the wrong sign of roll would give 200 %
        assert abs(pts[0, 1] - pts[1, 1]) < 0.02 * tilt
    else:
        acc = sol["x"]["sdd"][quarter]
        # 1e-2: dynamic amplification (omega / omega_1)^2 = 0.16 % plus the ramp's remnant
        assert eta[quarter, 0] == pytest.approx(acc * L / 2 / G, rel=0.01)
    p = model.pressure(sol, np.array([0.0]), np.array([0.1]))[quarter, 0]
    assert p == pytest.approx(1000 * G * (DEPTH + eta[quarter, 0] - 0.1), rel=0.01)


def test_3d_sway_and_pitch_match_the_2d_problem_across():
    w3 = 0.4
    common = dict(duration=4.0, interval=0.01)
    case3 = make_case({"kind": "combined", "components": [
        {"kind": "sway", "amplitude": 0.002, "period": 1.0}, {"kind": "pitch", "amplitude": 0.01, "period": 1.3}]},
        dimension=3, width=w3, gauges=[{"name": "g", "x": 0.5, "z": 0.39}], probes=[], **common)
    data2 = {"name": "t2", "tank": {"length": w3, "height": H, "dimension": 2}, "liquid": {"depth": DEPTH},
             "motion": {"kind": "combined", "components": [
                 {"kind": "surge", "amplitude": 0.002, "period": 1.0},
                 {"kind": "roll", "amplitude": -0.01, "period": 1.3}]},   # pitch lowers +z: roll the other way
             "run": {"duration": 4.0, "probe_interval": 0.01}}
    case2 = case_from_dict(data2)
    m3, t, s3 = solve(case3, n_modes=40)
    m2, _, s2 = solve(case2, n_modes=40)
    e3 = m3.eta(s3, np.array([0.5]), np.array([0.39]))
    e2 = m2.eta(s2, np.array([0.39]))
    assert np.max(np.abs(e3 - e2)) < 1e-12
    motion = TankMotion(case3)
    # the pitch's own sign, from TankMotion: at +z the tank goes down for pitch > 0
    assert motion.to_inertial(np.array([[0.5, 0.0, w3]]), 1.3 / 4)[0, 1] < motion.pivot[1]


def test_run_case_files_and_manifest(tmp_path):
    from slosh.cli import main
    assert main(["run", "spheric10-lateral-water", "--method", "linear", "--out", str(tmp_path),
                 "--set", "run.duration=1.0"]) == 0
    run = load_run(tmp_path)
    m = run.manifest
    assert {"method", "status", "case", "versions", "wall_time_s", "n_modes", "damping"} <= set(m)
    assert m["method"] == "linear" and m["status"] == "complete" and m["damping"] == 0.0
    assert m["case"]["motion"]["kind"] == "table"   # the experiment's tabulated roll
    assert list(run.probes) == ["sensor1"] and list(run.gauges) == ["left", "centre", "right"]
    assert run.probe_t[-1] == pytest.approx(1.0) and len(run.probe_t) == 1001
    assert np.all(run.gauges["centre"] == pytest.approx(0.093, abs=1e-4))  # the node of every excited mode
    header = (tmp_path / "gauges.csv").read_text().splitlines()[0]
    assert header == "t,left,centre,right"
    before = (tmp_path / "run.json").read_text()
    kept = run_case(load_case("spheric10-lateral-water", ["run.duration=1.0"]), tmp_path, resume=True)
    assert kept == json.loads(before) and (tmp_path / "run.json").read_text() == before


def test_damping_recorded(tmp_path):
    case = make_case({"kind": "surge", "amplitude": 0.001, "period": 1.0}, duration=0.2)
    m = run_case(case, tmp_path, damping=0.02, n_modes=12)
    assert m["damping"] == 0.02 and m["n_modes"] == 12 and "modal damping" in m["damping_model"]


@pytest.mark.parametrize("override", [
    ["tank.baffles=[{orientation='bottom', position=0.2, size=0.05}]"],
    ["tank.chamfers=[{corner='bottom-left', horizontal=0.1, vertical=0.05}]"],
])
def test_closed_form_refuses_other_sections(override, tmp_path):
    # the closed form is the rectangle's; other sections take their finite-element modes
    with pytest.raises(CaseError) as err:
        run_case(load_case("thesis-surge-2d", override), tmp_path, model="closed-form")
    assert err.value.key == "tank.baffles/chamfers" and "rectangular" in str(err.value)


def test_baffled_section_takes_its_finite_element_modes(tmp_path):
    case = load_case("thesis-surge-2d", ["tank.baffles=[{orientation='bottom', position=0.2, size=0.05}]",
                                         "run.duration=0.2"])
    manifest = run_case(case, tmp_path)
    assert manifest["modes"] == "finite-element" and manifest["status"] == "complete"


def test_probe_outside_the_liquid_section_is_refused(tmp_path):
    # P1, 0.02 m up the left wall, lies in the corner a 0.1 x 0.05 m chamfer cuts off
    case = load_case("thesis-surge-2d", ["tank.chamfers=[{corner='bottom-left', horizontal=0.1, vertical=0.05}]"])
    with pytest.raises(CaseError, match=r"probes\[0\] = 'P1': \(0, 0\.02\) m is not in the liquid"):
        run_case(case, tmp_path)


def test_bad_options_refused(tmp_path):
    with pytest.raises(CaseError, match="liquid.column"):
        run_case(load_case("dambreak-koshizuka-oka"), tmp_path)
    with pytest.raises(CaseError, match="damping"):
        run_case(load_case("hydrostatic"), tmp_path, damping=1.5)
    with pytest.raises(TypeError, match="spacing"):
        run_case(load_case("hydrostatic"), tmp_path, spacing=0.1)


def test_roll_coupling_matches_the_fe_stokes_joukowski_potential():
    """R_n / S_n of the closed-form Psi series against reference.modes, which solves for
    Psi by finite elements (pivot off the centre and above the bottom)."""
    from reference.modes import natural_modes
    case = load_case("spheric10-roof", ["motion.pivot=[0.3, 0.1]"])
    ax = LinearTank(case, n_modes=5).axes[0]
    ms = natural_modes(case.tank, case.depth, case.liquid.gravity, n=5,
                       couplings={"surge": None, "roll": case.pivot})
    for m in ms.modes[::2]:                       # the odd (antisymmetric) modes 1, 3, 5
        fe = m.coupling["roll"] / m.coupling["surge"]
        closed = ax["R"][m.n - 1] / ax["S"][m.n - 1]
        # 1e-5: P2 on the default mesh; measured 4e-8, 1.6e-6, 3.9e-6 for modes 1, 3, 5
        assert fe == pytest.approx(closed, rel=1e-5)
        assert m.coupling["surge"] == pytest.approx(ax["S"][m.n - 1] * math.sqrt(0.45), rel=1e-6) or \
            m.coupling["surge"] == pytest.approx(-ax["S"][m.n - 1] * math.sqrt(0.45), rel=1e-6)


# --------------------------------------------------------------------------- forces
def test_forces_at_rest_are_the_weight():
    case = load_case("hydrostatic")
    model, t, sol = solve(case, n_modes=20, substeps=1)
    F = model.forces(sol, t)
    weight = 1000 * 9.81 * case.depth * case.tank.length * case.tank.width
    # Gauss-Legendre of 64 points integrates the linear hydrostatic pressure exactly:
    # round-off only
    assert np.allclose(F[:, 1], -weight, rtol=1e-12)
    assert np.all(np.abs(F[:, [0, 2]]) < 1e-9 * weight)


@pytest.mark.parametrize("kind, amp, pivot", [("surge", 0.004, None), ("roll", 0.004, [0.5, 0.0]),
                                              ("roll", 0.004, [0.3, 0.7]), ("roll", 0.004, [0.3, 0.0]),
                                              ("roll", 0.004, [0.5, 0.7])])
def test_forces_are_the_liquid_momentum_balance(kind, amp, pivot):
    """The wall pressure integrated (LinearTank.forces) against the liquid's momentum:
    the horizontal force of the liquid on the tank is -M x_c'', x_c the liquid's
    centre of mass in the inertial frame, which linear theory puts at
    xi_c = int xi eta dx / (L h) in the tank frame (tilted with it in roll).  The two
    are independent routes through the modal solution (pressures at the walls against
    the surface), so their agreement checks the integration, its normals and the turn
    into the inertial frame."""
    motion = {"kind": kind, "amplitude": amp, "period_ratio": 0.77}
    if pivot is not None:
        motion["pivot"] = pivot
    case = make_case(motion, duration=4.0, interval=1e-3)
    model, t, sol = solve(case, n_modes=100, substeps=2)
    F = model.forces(sol, t)
    x = np.linspace(0.0, L, 4001)
    xi = x - L / 2
    xc = np.trapezoid(xi[None, :] * model.eta(sol, x), x, axis=1) / (L * DEPTH)
    # the rigid part: the tank frame's centre of the still liquid, (L/2, h/2), moved
    s = np.array([TankMotion(case).to_inertial(np.array([[L / 2 + c, DEPTH / 2]]), ti)[0, 0]
                  for c, ti in zip(xc, t)])
    mass = 1000 * L * DEPTH * case.tank.width
    momentum_force = -mass * np.gradient(np.gradient(s, t), t)
    inner = slice(50, -50)   # the one-sided differences at the ends
    scale = np.abs(F[:, 0]).max()
    # second differences at 1 ms of a signal of period 0.9 s: truncation about
    # (omega dt)^2 / 12 = 4e-6 relative: 1e-3 of the largest force.  Beside it, the
    # products linear theory leaves out and the two routes weigh differently: the tilt
    # times the dynamic vertical force (a pivot off the centre line heaves the liquid
    # by (x_p - L/2) theta), at most theta_max |Fy + M g|_max.  A sign or normal error
    # would change the sloshing part, which exceeds the force itself here (surge: 16 N
    # against 6.9 N; above the first resonance it opposes the rigid liquid's 9.5 N).
    second_order = np.abs(sol["x"]["theta"]).max() * np.abs(F[:, 1] + mass * G).max()
    assert np.max(np.abs(F[inner, 0] - momentum_force[inner])) < 1e-3 * scale + 2 * second_order


def test_roll_moment_is_the_weight_lever_when_slow():
    """Rolled slowly (25 natural periods), the liquid's moment on the tank about the
    pivot is its weight's, -M g (x_c - x_p), with x_c its centre of mass in the
    inertial frame (linear theory's tilted surface shifts it by int xi eta dx / (L h)
    in the tank frame)."""
    case = make_case({"kind": "roll", "amplitude": 0.01, "period_ratio": 25.0, "ramp": 3.0, "pivot": [0.3, 0.1]},
                     duration=3.5 * 25 * T1, interval=0.05)
    model, t, sol = solve(case, n_modes=60, substeps=2)
    F = model.forces(sol, t)
    x = np.linspace(0.0, L, 4001)
    xc = np.trapezoid((x - L / 2)[None, :] * model.eta(sol, x), x, axis=1) / (L * DEPTH)
    motion = TankMotion(case)
    centre = np.array([motion.to_inertial(np.array([[L / 2 + c, DEPTH / 2]]), ti)[0, 0] for c, ti in zip(xc, t)])
    mass = 1000 * L * DEPTH * case.tank.width
    weight_moment = -mass * G * (centre - case.pivot[0])
    # the dynamic moment is (omega / omega_1)^2 = 0.16 % of the static one, the ramp's
    # remnant 0.2 %: 1 % of the moment's swing (the pivot's offset from the centre adds
    # a constant 98 N m, left out of the scale; measured 0.45 %).  The tilted surface's
    # shift of the centre of mass is half of the swing: without it the check is 50 % off
    swing = np.abs(weight_moment - weight_moment.mean()).max()
    assert np.max(np.abs(F[:, 2] - weight_moment)) < 0.01 * swing
    # a level surface in the inertial frame carries no horizontal force
    assert np.abs(F[:, 0]).max() < 0.01 * mass * G * 0.01


def test_run_case_writes_forces(tmp_path):
    case = load_case("forced-surge")
    run_case(case, tmp_path)
    r = load_run(tmp_path)
    assert list(r.forces) == ["Fx", "Fy", "Mz"] and r.force_t.size == r.probe_t.size
    assert r.manifest["outputs"]["forces"] == "forces.csv"
    assert np.all(np.isfinite(r.forces["Fx"])) and np.abs(r.forces["Fx"]).max() > 1.0
