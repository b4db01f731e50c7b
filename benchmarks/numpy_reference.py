"""Plain-NumPy reference of one drill-string Monte Carlo time step (benchmark baseline).

Mirrors crates/stickslip-core/src/{model,sim}.rs (the Rust is the spec), including
the order of every floating-point operation, so that with the noise off a sample
reproduces Rust's `simulate` to round-off. Two sources of 1-ulp differences remain:
`np.exp` (NumPy's SIMD exp, not libm's; `libm_exp=True` uses `math.exp`) and
Rust's `powi(4)`, mirrored as (x*x)*(x*x). Frame: top clamped, rock at omega,
u = omega - v_bit (backward difference); the bit is the last DOF.
State arrays are [n_dofs, n_samples]; each step loops over the DOFs in Python
(the Thomas recurrences are sequential) with NumPy operations over the samples.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

Arr = np.ndarray
# Params::paper(): sections (length m, OD m, ID m, elements[, rho, G]) from the top to the bit.
PAPER: dict[str, Any] = dict(
    sections=[(1000.0, 0.127, 0.095, 20), (200.0, 0.2286, 0.0762, 10)],
    density_kg_m3=7850.0, shear_modulus_pa=7.9e10, tip_inertia_kg_m2=0.0,
    cutting_torque_nm=5e3, cutting_ripple_nm=1e3, n_cutters=3.0, wob_n=4e5, bit_radius_m=0.22,
    mu_static=0.3, mu_sb=0.3, mu_cb=0.21, gamma_b_s_per_rad=0.9, stick_band_rad_s=0.1,
    noise_intensity=15.0, rock_speed_rad_s=10.0, alpha_per_s=0.03, beta_s=0.03, dt_s=0.002)


def _tri_mul(d: Arr, o: Arr, x: Arr) -> Arr:
    """Tridiag::mul_vec on [n, S] columns, same operation order."""
    s = d[:, None] * x
    s[1:] += o[:, None] * x[:-1]
    s[:-1] += o[:, None] * x[1:]
    return s


def _factor(d: Arr, o: Arr) -> tuple[Arr, Arr]:
    """TridiagFactor::new: returns (l, dinv); forward y_j -= l_j y_{j-1}, back (y_j - o_j x_{j+1}) dinv_j."""
    n = len(d)
    l, dinv = np.zeros(n), np.zeros(n)
    p = float(d[0])
    dinv[0] = 1.0 / p
    for j in range(1, n):
        l[j] = o[j - 1] / p
        p = d[j] - l[j] * o[j - 1]
        dinv[j] = 1.0 / p
    return l, dinv


def _solve(l: Arr, o: Arr, dinv: Arr, b: Arr) -> Arr:
    """TridiagFactor::solve on [n, S] columns."""
    y, n = b.copy(), len(l)
    for j in range(1, n):
        y[j] -= l[j] * y[j - 1]
    y[n - 1] *= dinv[n - 1]
    for j in range(n - 2, -1, -1):
        y[j] = (y[j] - o[j] * y[j + 1]) * dinv[j]
    return y


@dataclass
class Model:
    """Integrator of sim.rs: matrices (diag, off), Thomas factors of A = M + dt/2 C, constants."""
    n: int
    dt: float
    mass: tuple[Arr, Arr]
    stiff: tuple[Arr, Arr]
    damp: tuple[Arr, Arr]
    bm: tuple[Arr, Arr]            # M - dt/2 C
    bk: tuple[Arr, Arr]            # -dt K
    fl: Arr                        # Thomas factor of A: l, off, dinv
    foff: Arr
    fdinv: Arr
    g: float                       # bit velocity change per unit bit torque in one step
    top_k: float
    omega_max: float               # highest natural frequency, rad/s (limit dt < 2/omega_max)
    compliance: float              # static compliance top to bit, sum l/GJ, rad/(N m)
    c: dict[str, float]            # bit-rock constants


def build(params: dict[str, Any] | None = None) -> Model:
    """Assemble the clamped FE string and precompute the step (Integrator::new)."""
    unknown = set(params or {}) - set(PAPER)
    if unknown:
        raise KeyError(f"unknown parameters {sorted(unknown)}")
    p = {**PAPER, **(params or {})}
    els: list[tuple[float, float, float]] = []          # (l, GJ, rho J) per element
    for L, od, id_, ne, *rest in p["sections"]:
        rho, G = rest or (p["density_kg_m3"], p["shear_modulus_pa"])
        od2, id2 = od * od, id_ * id_
        j = math.pi / 32.0 * (od2 * od2 - id2 * id2)    # Rust powi(4) = (x*x)*(x*x)
        els += [(L / ne, G * j, rho * j)] * int(ne)
    n = len(els)
    md, mo, kd, ko = np.zeros(n + 1), np.zeros(n), np.zeros(n + 1), np.zeros(n)
    for e, (l, gj, rj) in enumerate(els):               # assemble_free, same accumulation order
        ke, me = gj / l, rj * l / 6.0
        kd[e] += ke; kd[e + 1] += ke; ko[e] -= ke
        md[e] += 2.0 * me; md[e + 1] += 2.0 * me; mo[e] += me
    md[n] += p["tip_inertia_kg_m2"]
    M, K = (md[1:], mo[1:]), (kd[1:], ko[1:])           # clamp the top node
    dt, al, be = p["dt_s"], p["alpha_per_s"], p["beta_s"]
    C = tuple(al * x + be * y for x, y in zip(M, K))
    A = tuple(x + 0.5 * dt * y for x, y in zip(M, C))
    Bm = tuple(x + (-0.5 * dt) * y for x, y in zip(M, C))
    Bk = tuple(-dt * x + 0.0 * x for x in K)
    fl, fdinv = _factor(*A)
    dense = lambda t: np.diag(t[0]) + np.diag(t[1], 1) + np.diag(t[1], -1)
    Li = np.linalg.inv(np.linalg.cholesky(dense(M)))
    w_max = math.sqrt(max(np.linalg.eigvalsh(Li @ dense(K) @ Li.T).max(), 0.0))
    if not dt < 2.0 / w_max:
        raise ValueError(f"dt_s = {dt} is unstable: needs dt < 2/omega_max = {2.0 / w_max:.6e} s")
    wr, S = p["wob_n"] * p["bit_radius_m"], p["noise_intensity"]
    c = dict(omega=p["rock_speed_rad_s"], a=p["cutting_torque_nm"], b=p["cutting_ripple_nm"],
             n_omega=p["n_cutters"] * p["rock_speed_rad_s"], wr_mu1=wr * p["mu_static"],
             wr_cb=wr * p["mu_cb"], wr_d=wr * (p["mu_sb"] - p["mu_cb"]),
             gamma=p["gamma_b_s_per_rad"], band=p["stick_band_rad_s"],
             noise_amp=math.sqrt(2.0 * math.pi * S / dt))
    return Model(n, dt, M, K, C, Bm, Bk, fl, A[1].copy(), fdinv, dt * fdinv[-1],
                 els[0][1] / els[0][0], w_max, sum(l / gj for l, gj, _ in els), c)


def simulate_batch(model: Model, n_samples: int, n_steps: int, seed: int, law: str = "paper",
                   record_every: int = 1, libm_exp: bool = False) -> dict[str, Arr]:
    """n_samples paths from rest, stepped like sim.rs `simulate`: n_steps + 1 advances
    (step i at t_i = i dt), recorded at i = 0, k, 2k, ... <= n_steps.
    Returns t [n_rec], q_bit, u, torque [n_rec, n_samples] (q_i, u_i = omega - v_{i-1/2},
    T_i), and the final state q, v [n_dofs, n_samples] (q_{n+1}, v_{n+1/2})."""
    if law not in ("paper", "karnopp") or record_every < 1 or n_samples < 1 or n_steps < 0:
        raise ValueError("law must be 'paper' or 'karnopp'; record_every, n_samples >= 1")
    m, c, ns, k = model, model.c, int(n_samples), int(record_every)
    n, nb, dt, karnopp = m.n, m.n - 1, m.dt, law == "karnopp"
    mul, add, sub, cpy = np.multiply, np.add, np.subtract, np.copyto
    full = lambda x: np.full(ns, float(x))               # array operands beat Python scalars
    rows = lambda x: [r for r in np.repeat(np.asarray(x, float)[:, None], ns, axis=1)]
    q, v, y, s, w = (np.zeros((n, ns)) for _ in range(5))
    lo, up, w1 = (np.zeros((max(n - 1, 0), ns)) for _ in range(3))
    z, oth, u, au, ex, sg, t1, tq, vf, hold, vk, tmp = (np.zeros(ns) for _ in range(12))
    stick, stuck, cross = (np.zeros(ns, bool) for _ in range(3))
    om, neg_gam, wr_d, wr_cb, band, g_, wr_mu1, zero = map(full, (
        c["omega"], -c["gamma"], c["wr_d"], c["wr_cb"], c["band"], m.g, c["wr_mu1"], 0.0))
    bmd, bkd = m.bm[0][:, None], m.bk[0][:, None]
    bmo, bko = m.bm[1][:, None], m.bk[1][:, None]
    fwd = list(zip(y[:-1], rows(m.fl[1:]), lo, s[1:], y[1:], list(up[1:]) + [None]))
    back = list(zip(v[nb - 1::-1] if nb else [], v[:0:-1], rows(m.foff[::-1]),
                    y[nb - 1::-1] if nb else [], rows(m.fdinv[-2::-1])))
    dinv_b, dt_a = full(m.fdinv[-1]), full(dt)
    rng = np.random.default_rng(seed)
    amp, a, b, n_om = c["noise_amp"], c["a"], c["b"], c["n_omega"]
    n_rec = n_steps // k + 1
    rq, ru, rt = (np.empty((n_rec, ns)) for _ in range(3))

    def kinetic(dirn: Arr, out: Arr) -> None:             # dir * (wr_cb + wr_d exp(-gamma |u|))
        mul(au, neg_gam, out=ex)
        if libm_exp:
            ex[:] = [math.exp(x) for x in ex.tolist()]
        else:
            np.exp(ex, out=ex)
        mul(ex, wr_d, out=ex); add(ex, wr_cb, out=ex); mul(dirn, ex, out=out)

    for i in range(n_steps + 1):
        rec = i % k == 0
        if rec:
            cpy(rq[i // k], q[nb])
        oth.fill(a + b * math.sin(n_om * (i * dt)))       # a + b sin(N omega t_i)
        if amp > 0.0:
            rng.standard_normal(out=z); mul(z, amp, out=z); add(oth, z, out=oth)
        sub(om, v[nb], out=u); np.abs(u, out=au)
        if i == 0:  # v_{-1/2} = v0 - dt/2 M^-1 (T_0 e_bit - C v0 - K q0), T_0 kinetic at u_0
            np.sign(u, out=sg); kinetic(sg, t1); add(oth, t1, out=vk)   # vk = forced
            rhs = -_tri_mul(*m.stiff, q) - _tri_mul(*m.damp, v)
            rhs[nb] += vk
            v -= 0.5 * dt * _solve(*_factor(*m.mass), m.mass[1], rhs)
        # right-hand side (M - dt/2 C) v + (-dt K) q fused with the forward sweep, top to bit
        mul(v, bmd, out=s); mul(q, bkd, out=w); add(s, w, out=s)
        if n > 1:
            mul(v[:-1], bmo, out=lo); mul(q[:-1], bko, out=w1); add(lo, w1, out=lo)
            mul(v[1:], bmo, out=up); mul(q[1:], bko, out=w1); add(up, w1, out=up)
            add(s[0], up[0], out=y[0])
        else:
            cpy(y[0], s[0])
        for yp, lj, loj, sj, yj, upj in fwd:              # y_j = (s_j + (lo_j - l_j y_{j-1})) + up_j
            mul(yp, lj, out=yj); sub(loj, yj, out=yj); add(sj, yj, out=yj)
            if upj is not None:
                add(yj, upj, out=yj)
        mul(y[nb], dinv_b, out=vf)                        # bit velocity with zero bit torque
        if i == 0:                                        # t1 = forced - other, as in Rust
            sub(vk, oth, out=t1); mul(vk, g_, out=tmp); add(vf, tmp, out=v[nb]); stick.fill(False)
        elif not karnopp:                                 # paper: static W r mu1 inside |u| <= e
            np.less_equal(au, band, out=stick); np.sign(u, out=sg); kinetic(sg, t1)
            cpy(t1, wr_mu1, where=stick); add(oth, t1, out=tmp); mul(tmp, g_, out=tmp)
            add(vf, tmp, out=v[nb])
        else:                                             # Karnopp: hold torque for u_{i+1/2} = 0
            sub(om, vf, out=hold); np.divide(hold, g_, out=hold); sub(hold, oth, out=hold)
            np.sign(u, out=sg); np.sign(hold, out=tmp); cpy(sg, tmp, where=np.equal(u, zero))
            kinetic(sg, t1); add(oth, t1, out=tmp); mul(tmp, g_, out=tmp); add(vf, tmp, out=vk)
            sub(om, vk, out=tmp); mul(tmp, u, out=tmp); np.less_equal(tmp, zero, out=cross)
            np.abs(hold, out=tmp); np.less_equal(tmp, wr_mu1, out=stick)
            np.logical_or(stuck, cross, out=cross); np.logical_and(stick, cross, out=stick)
            cpy(t1, hold, where=stick); cpy(vk, om, where=stick); cpy(v[nb], vk)
        add(oth, t1, out=tq)
        cpy(stuck, stick)
        for vj, vn, oj, yj, dj in back:                   # v_j = (y_j - off_j v_{j+1}) dinv_j
            mul(vn, oj, out=vj); sub(yj, vj, out=vj); mul(vj, dj, out=vj)
        mul(v, dt_a, out=w); add(q, w, out=q)
        if rec:
            cpy(ru[i // k], u); cpy(rt[i // k], tq)
    bad = ~np.isfinite(rq).all(axis=1)
    if bad.any():
        raise FloatingPointError(f"diverged at t = {np.argmax(bad) * k * dt} s")
    return dict(t=np.arange(n_rec) * k * dt, q_bit=rq, u=ru, torque=rt, q=q, v=v)
