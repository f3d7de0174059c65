"""Independent reference implementation of the morphwing_wing deployment models with SciPy.

Used by tests/wing (cross-checks of the Rust crate) and tests/bench/wing (timing). Written from
the paper and the crate's documented physics, not translated from the Rust code:

* parameters are read from the crate's shipped YAML (crates/wing-model/config/wing.yaml) with
  PyYAML, derived quantities (eq. (18), eq. (23), rod length) recomputed here;
* ``paper-chain``: M_ij = m (n - max(i, j)), K = k I (eq. (28)), and an exact modal solution with
  scipy.linalg.eigh;
* ``nonlinear``: eq. (26) with its sign corrected, per unit;
* ``coupled``: two formulations, the analytic one (M = G C G + diag(h), used by the benchmark as
  "the same ODEs") and ``coupled-bodies``, which builds M from the positions of every body by
  complex-step Jacobians and the velocity terms from finite differences of M, so that it shares
  no algebra with the crate;
* locks, plastic fold-stop impacts and rest contacts as linear complementarity problems, solved
  here by enumerating the active sets (the crate uses Murty's pivoting); degenerate releases are
  decided by probing each candidate set a short time ahead (the crate uses a jerk-level LCP);
* integration with scipy.integrate.solve_ivp (RK45) and its event location.
"""

from __future__ import annotations

import copy
import itertools
import math
import pathlib
from dataclasses import dataclass, field

import numpy as np
import yaml
from scipy.integrate import solve_ivp
from scipy.linalg import eigh
from scipy.optimize import brentq

REPO = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_YAML = REPO / "crates" / "wing-model" / "config" / "wing.yaml"
HALF_PI = math.pi / 2.0


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in (over or {}).items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def load_params(overrides: dict | None = None) -> dict:
    """The shipped defaults, with ``overrides`` (a nested dict like the YAML) merged in."""
    if not DEFAULT_YAML.is_file():
        raise FileNotFoundError(f"default wing parameters not found: {DEFAULT_YAML}")
    with open(DEFAULT_YAML) as f:
        base = yaml.safe_load(f)
    return _merge(base, overrides or {})


@dataclass
class Derived:
    n: int
    model: str
    l: float
    big_k: float
    m1: float
    m2: float
    stop: float | None
    q0: float
    chain_m: float = 0.0
    chain_k: float = 0.0
    stroke: float = 0.0
    c: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


def derive(p: dict, model: str, n: int) -> Derived:
    g = p["geometry"]
    u = p["unit"]
    s = u["spring"]
    cr = u["crease"]
    l = 0.5 * (g["rib_spacing_expanded_m"] - g["rib_spacing_folded_m"])
    k1 = s["youngs_modulus_pa"] * s["wire_diameter_m"] ** 4 / (64.0 * s["mean_coil_diameter_m"] * s["active_coils"])
    big_k = 3.0 * k1 + 7.0 * cr["stiffness_per_length_n_per_rad"] * cr["length_m"]
    stop = HALF_PI if (model != "paper-chain" and p["simulation"]["fold_stop"]) else None
    d = Derived(n=n, model=model, l=l, big_k=big_k, m1=u["moving_rib_mass_kg"], m2=u["rod_mass_kg"],
                stop=stop, q0=g["release_angle_rad"])
    if model == "paper-chain":
        t1 = p["paper_chain"]["single_unit_time_s"]
        w = math.pi / (2.0 * t1)
        stroke = g["rib_spacing_expanded_m"] - g["rib_spacing_folded_m"]
        m = p["paper_chain"].get("equivalent_mass_kg")
        if m is None:
            m = 2.0 * big_k * HALF_PI ** 2 / (w * w * stroke * stroke)
        d.chain_m, d.chain_k, d.stroke = m, m * w * w, stroke
        d.q0 = stroke * g["release_angle_rad"] / HALF_PI  # compression xi = -x
    if model in ("coupled", "coupled-bodies"):
        c = np.zeros((n, n))
        for i in range(n):
            for mass, own in ((d.m1, 1.0), (3 * d.m2, 0.25), (3 * d.m2, 0.75)):
                coef = np.array([1.0 if j < i else (own if j == i else 0.0) for j in range(n)])
                c += mass * np.outer(coef, coef)
        d.c = c
    return d


# --------------------------------------------------------------------------------------------
# equations of motion: M(q) and Q(q, v)


def mass_matrix(d: Derived, q: np.ndarray) -> np.ndarray:
    n, l = d.n, d.l
    if d.model == "paper-chain":
        return d.chain_m * np.array([[n - max(i, j) for j in range(n)] for i in range(n)], float)
    if d.model == "nonlinear":
        a = 2 * d.m1 + 3 * d.m2
        return np.diag(2.0 * ((a * np.sin(q) ** 2 + d.m2) * l * l))
    if d.model == "coupled":
        gv = -2.0 * l * np.sin(q)
        h = 0.5 * d.m2 * l * l * (3 * np.cos(q) ** 2 + 1)
        return np.outer(gv, gv) * d.c + np.diag(h)
    if d.model == "coupled-bodies":
        return _bodies_mass(d, q)
    raise ValueError(d.model)


def forces(d: Derived, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    l = d.l
    if d.model == "paper-chain":
        return -d.chain_k * q
    if d.model == "nonlinear":
        a = 2 * d.m1 + 3 * d.m2
        return -(2 * d.big_k * q + a * l * l * np.sin(2 * q) * v * v)
    if d.model == "coupled":
        gv = -2.0 * l * np.sin(q)
        w = -2.0 * l * np.cos(q) * v * v
        dh = -1.5 * d.m2 * l * l * np.sin(2 * q)
        return -(gv * (d.c @ w) + 0.5 * dh * v * v + 2 * d.big_k * q)
    if d.model == "coupled-bodies":
        return _bodies_forces(d, q, v)
    raise ValueError(d.model)


def potential(d: Derived, q: np.ndarray) -> float:
    if d.model == "paper-chain":
        return 0.5 * d.chain_k * float(q @ q)
    return d.big_k * float(q @ q)


# --- coupled model from body positions (independent derivation) ---------------------------


def _body_points(d: Derived, q):
    """Spanwise/lateral positions of every translating body's centre, with masses; works on
    complex q (complex-step differentiation)."""
    l = d.l
    pts = []
    x_in = 0.0
    for i in range(d.n):
        c, s = np.cos(q[i]), np.sin(q[i])
        # three rod pairs in three planes through the span line; per pair: rod 1 hinged on the
        # inboard rib, rod 2 on this unit's moving rib, joined at the knee (l cos, l sin)
        for _ in range(3):
            pts.append((d.m2, x_in + 0.5 * l * c, 0.5 * l * s))
            pts.append((d.m2, x_in + 1.5 * l * c, 0.5 * l * s))
        x_out = x_in + 2.0 * l * c  # + the folded spacing, a constant
        pts.append((d.m1, x_out, 0.0))
        x_in = x_out
    return pts


def _bodies_mass(d: Derived, q: np.ndarray) -> np.ndarray:
    n = d.n
    hstep = 1e-30
    pts0 = _body_points(d, q.astype(complex))
    nb = len(pts0)
    jx = np.zeros((nb, n))
    jy = np.zeros((nb, n))
    for j in range(n):
        qc = q.astype(complex)
        qc[j] += 1j * hstep
        for b, (_, x, y) in enumerate(_body_points(d, qc)):
            jx[b, j] = np.imag(x) / hstep
            jy[b, j] = np.imag(y) / hstep
    masses = np.array([p[0] for p in pts0])
    m = (jx.T * masses) @ jx + (jy.T * masses) @ jy
    # rotation: six slender rods per unit, angular rate theta_i', J = m2 l^2 / 12 about the centre
    m += np.diag(np.full(n, 6.0 * d.m2 * d.l ** 2 / 12.0))
    return m


def _bodies_forces(d: Derived, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Q = dT/dq - (dM/dt) v - dV/dq, derivatives of M by central differences."""
    n = d.n
    h = 1e-6
    dm = []
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        dm.append((_bodies_mass(d, q + e) - _bodies_mass(d, q - e)) / (2 * h))
    dt_dq = np.array([0.5 * v @ dm[k] @ v for k in range(n)])
    mdot_v = sum(dm[j] * v[j] for j in range(n)) @ v
    return dt_dq - mdot_v - 2 * d.big_k * q


# --------------------------------------------------------------------------------------------
# constrained dynamics


def accelerations(d: Derived, q, v, free: list[int]) -> np.ndarray:
    acc = np.zeros(d.n)
    if free:
        m = mass_matrix(d, q)
        f = forces(d, q, v)
        acc[free] = np.linalg.solve(m[np.ix_(free, free)], f[free])
    return acc


def kinetic(d: Derived, q, v) -> float:
    return 0.5 * float(v @ mass_matrix(d, q) @ v)


def lcp_enumerate(a: np.ndarray, qv: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """w = q + A z >= 0, z >= 0, w.z = 0, by trying every active set (smallest first)."""
    m = len(qv)
    scale = max(1e-300, float(np.max(np.abs(qv))) if m else 1.0)
    for k in range(m + 1):
        for act in itertools.combinations(range(m), k):
            z = np.zeros(m)
            if act:
                idx = list(act)
                z[idx] = np.linalg.solve(a[np.ix_(idx, idx)], -qv[idx])
            w = qv + a @ z
            if np.all(z >= -tol * scale) and np.all(w >= -tol * scale):
                return np.maximum(z, 0.0)
    raise RuntimeError("LCP has no solution")


@dataclass
class Result:
    lock_time: list
    lock_state: list
    lock_energy: list
    events: list
    nfev: int = 0


def simulate(p: dict, model: str, n: int, lock: bool = True, max_time: float | None = None) -> Result:
    """Event-driven deployment with solve_ivp (RK45) at the tolerances of ``p``."""
    d = derive(p, model, n)
    sim = p["simulation"]
    rtol, atol, max_step = sim["rtol"], sim["atol"], sim["max_step_s"]
    t_max = sim["max_time_s"] if max_time is None else max_time
    e_snap = p["lock"]["energy_absorption_j"]
    q = np.full(n, d.q0)
    v = np.zeros(n)
    status = ["free"] * n
    res = Result([None] * n, ["UNLOCKED"] * n, [None] * n, [])
    crossed = [False] * n
    t = 0.0

    def free_list():
        return [i for i in range(n) if status[i] == "free"]

    def not_locked():
        return [i for i in range(n) if status[i] != "locked"]

    def minv_cols(qq, fset, cols):
        m = mass_matrix(d, qq)[np.ix_(fset, fset)]
        out = []
        for c in cols:
            e = np.zeros(len(fset))
            e[fset.index(c)] = 1.0
            col = np.zeros(n)
            col[fset] = np.linalg.solve(m, e)
            out.append(col)
        return out

    def reactions(qq, vv):
        fr = free_list()
        acc = accelerations(d, qq, vv, fr)
        m = mass_matrix(d, qq)
        f = forces(d, qq, vv)
        return {pidx: f[pidx] - m[pidx] @ acc for pidx in range(n) if status[pidx] == "held"}

    def probe_consistent(qq, vv, held_set, cand):
        """Integrate a short time with ``held_set`` of ``cand`` held; consistent if held units'
        reactions stay >= 0 and free ones move away from the stop."""
        saved = status[:]
        for c in cand:
            status[c] = "held" if c in held_set else "free"
        fr = free_list()
        tau = 1e-4

        def rhs(_t, y):
            acc = accelerations(d, y[:n], y[n:], fr)
            dy = np.zeros(2 * n)
            dy[fr] = y[n:][fr]
            dy[n:][fr] = acc[fr]
            return dy

        sol = solve_ivp(rhs, (0.0, tau), np.concatenate([qq, vv]), rtol=1e-12, atol=1e-14)
        y = sol.y[:, -1]
        ok = True
        z = reactions(y[:n], y[n:])
        for c in cand:
            if c in held_set and z[c] < 0:
                ok = False
            if c not in held_set and y[n + c] > 0:
                ok = False
        status[:] = saved
        return ok

    def rest_contacts(qq, vv):
        if d.stop is None:
            return
        vs = max(1.0, float(np.max(np.abs(vv))))
        cand = [k for k in range(n) if status[k] != "locked" and abs(qq[k] - d.stop) <= 1e-12 and abs(vv[k]) <= 1e-12 * vs]
        if not cand:
            return
        before = status[:]
        for k in cand:
            status[k] = "free"
            qq[k] = d.stop
            vv[k] = 0.0
        fset = not_locked()
        acc = accelerations(d, qq, vv, fset)
        cols = minv_cols(qq, fset, cand)
        a = np.array([[cols[c][r] for c in range(len(cand))] for r in cand])
        z = lcp_enumerate(a, -acc[cand])
        w = -acc[cand] + a @ z
        ascale = max(1e-300, float(np.max(np.abs(acc[fset]))))
        tol = 1e-8 * ascale
        hold = [z[c] > tol for c in range(len(cand))]
        degenerate = [cand[c] for c in range(len(cand)) if z[c] <= tol and w[c] <= tol]
        if degenerate:
            base_held = {cand[c] for c in range(len(cand)) if hold[c]}
            choice = None
            for k in range(len(degenerate) + 1):
                for sub in itertools.combinations(degenerate, k):
                    hs = base_held | set(sub)
                    if probe_consistent(qq.copy(), vv.copy(), hs, cand):
                        choice = hs
                        break
                if choice is not None:
                    break
            if choice is not None:
                hold = [c in choice for c in cand]
        for ci, c in enumerate(cand):
            status[c] = "held" if hold[ci] else "free"
            if hold[ci] and before[c] != "held":
                res.events.append((t, c + 1, "FOLD_STOP_HOLD"))
            if not hold[ci] and before[c] == "held":
                res.events.append((t, c + 1, "FOLD_STOP_RELEASE"))

    def stop_dof(qq, vv, i):
        t0 = kinetic(d, qq, vv)
        m = mass_matrix(d, qq)
        others = [k for k in range(n) if k != i and status[k] == "free"]
        if others:
            pm = m @ vv
            vv[others] = np.linalg.solve(m[np.ix_(others, others)], pm[others])
        vv[i] = 0.0
        return max(0.0, t0 - kinetic(d, qq, vv))

    def impact(qq, vv, hitting):
        for i in hitting:
            qq[i] = d.stop
        contact = list(hitting) + [k for k in range(n) if status[k] == "held" and k not in hitting]
        fset = not_locked()
        cols = minv_cols(qq, fset, contact)
        a = np.array([[cols[c][r] for c in range(len(contact))] for r in contact])
        z = lcp_enumerate(a, -vv[contact])
        for c in range(len(contact)):
            vv -= z[c] * cols[c]
        for c, pidx in enumerate(contact):
            if z[c] > 0:
                vv[pidx] = 0.0

    rest_contacts(q, v)
    repeats = 0
    last_t = -1.0
    while t < t_max:
        if lock and all(s == "locked" for s in status):
            break
        fr = free_list()
        tail_end = None
        if not lock and all(crossed):
            tail_end = max(x for x in res.lock_time) + sim["free_run_tail_s"]
            if t >= tail_end:
                break
        events = []
        kinds = []
        for i in fr:
            if lock or not crossed[i]:
                ev = (lambda i: lambda _t, y: y[i])(i)
                ev.terminal, ev.direction = True, -1
                events.append(ev)
                kinds.append(("cross", i))
            if d.stop is not None:
                ev = (lambda i: lambda _t, y: y[i] - d.stop - 1e-12)(i)
                ev.terminal, ev.direction = True, 1
                events.append(ev)
                kinds.append(("contact", i))
        for pidx in [k for k in range(n) if status[k] == "held"]:
            ev = (lambda pidx: lambda _t, y: reactions(y[:n], y[n:])[pidx])(pidx)
            ev.terminal, ev.direction = True, -1
            events.append(ev)
            kinds.append(("release", pidx))

        def rhs(_t, y):
            acc = accelerations(d, y[:n], y[n:], fr)
            dy = np.zeros(2 * n)
            dy[fr] = y[n:][fr]
            dy[n:][fr] = acc[fr]
            return dy

        t_end = t_max if tail_end is None else min(t_max, tail_end)
        sol = solve_ivp(rhs, (t, t_end), np.concatenate([q, v]), method="RK45", rtol=rtol, atol=atol,
                        max_step=max_step, events=events)
        res.nfev += sol.nfev
        hit = [(te[0], k) for k, te in enumerate(sol.t_events) if len(te)]
        if not hit:
            t = sol.t[-1]
            q, v = sol.y[:n, -1].copy(), sol.y[n:, -1].copy()
            continue
        t_ev, k0 = min(hit)
        y = sol.y_events[k0][0].copy()
        q, v = y[:n].copy(), y[n:].copy()
        if abs(t_ev - last_t) <= 1e-12:
            repeats += 1
            if repeats > 4 * n + 8:
                raise RuntimeError(f"events repeat at t = {t_ev}")
        else:
            repeats = 0
        last_t = t_ev
        t = t_ev
        # every event that happens at this state
        todo = []
        qs = max(1.0, float(np.max(np.abs(q))))
        for kind, i in kinds:
            if kind == "cross" and q[i] <= 1e-12 * qs:
                todo.append((kind, i))
            elif kind == "contact" and q[i] - d.stop >= -1e-12 and v[i] >= 0:
                todo.append((kind, i))
        if kinds[k0][0] == "release":
            z = reactions(q, v)
            zs = max(1e-300, max(abs(x) for x in z.values()))
            todo += [("release", pidx) for pidx, zz in z.items() if zz <= 1e-12 * zs]
        contacts = []
        for kind, i in todo:
            if kind == "cross":
                if lock:
                    q[i] = 0.0
                    e = stop_dof(q, v, i)
                    v[i] = 0.0
                    status[i] = "locked"
                    crossed[i] = True
                    res.lock_time[i] = t
                    res.lock_energy[i] = e
                    res.lock_state[i] = "LOCKED" if e >= e_snap else "LOCK_FAILED"
                    res.events.append((t, i + 1, res.lock_state[i]))
                else:
                    qq, vv = q.copy(), v.copy()
                    qq[i] = 0.0
                    e = stop_dof(qq, vv, i)
                    crossed[i] = True
                    res.lock_time[i] = t
                    res.lock_energy[i] = e
                    res.events.append((t, i + 1, "EQUILIBRIUM"))
            elif kind == "contact":
                contacts.append(i)
            elif kind == "release":
                status[i] = "free"
                res.events.append((t, i + 1, "FOLD_STOP_RELEASE"))
        if contacts:
            impact(q, v, contacts)
        rest_contacts(q, v)
    return res


# --------------------------------------------------------------------------------------------
# the paper chain's exact modal solution


def chain_modal_first_zero(n: int, t1: float) -> list[float]:
    """First equilibrium times of the free paper chain (equal initial compressions), root first."""
    w2 = (math.pi / (2 * t1)) ** 2
    m = np.array([[n - max(i, j) for j in range(n)] for i in range(n)], float)
    lam, modes = eigh(np.eye(n) * w2, m)
    w = np.sqrt(lam)
    c = np.linalg.solve(modes, -np.ones(n))

    def x(t, i):
        return float((modes[i] * c) @ np.cos(w * t))

    out = []
    dt = 2 * math.pi / w.max() / 256
    for i in range(n):
        t = dt
        while x(t, i) < 0:
            t += dt
        out.append(brentq(x, t - dt, t, args=(i,), xtol=1e-15))
    return out
