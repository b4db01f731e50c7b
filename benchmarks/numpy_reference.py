"""Plain-NumPy reference of the drill-string Monte Carlo time step (benchmark baseline).

Mirrors crates/stickslip-core/src/{model,sim}.rs (clamped FE string, velocity-form central
difference, Thomas sweep top -> bit with the bit-rock law at the bit: v_bit = v_free + g T)
in the operation order of the unfused kernel of commit 1730f91: with `libm_exp=True` its
noise-free `simulate` paths are reproduced bit for bit (checked: 60 s, both laws, omega =
10, 35). The FMA kernel (f1e688d on) cannot be, NumPy having no fused multiply-add: Karnopp
and omega = 35 agree to ~1e-13, but the paper law's stick chatter doubles a 1-ulp difference
every ~0.1 s (paths part after ~2 s at omega = 10). State arrays are [n_dofs, n_samples];
each step loops over the DOFs in Python with NumPy operations over the samples.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

Arr = np.ndarray
Tri = tuple[Arr, Arr]  # symmetric tridiagonal matrix: (diag [n], off [n-1])
# Params::paper(); sections (length m, OD m, ID m, elements[, rho, G]) from the top to the bit.
PAPER: dict[str, Any] = dict(
    sections=[(1000.0, 0.127, 0.095, 20), (200.0, 0.2286, 0.0762, 10)],
    density_kg_m3=7850.0, shear_modulus_pa=7.9e10, tip_inertia_kg_m2=0.0,
    cutting_torque_nm=5e3, cutting_ripple_nm=1e3, n_cutters=3.0, wob_n=4e5, bit_radius_m=0.22,
    mu_static=0.3, mu_sb=0.3, mu_cb=0.21, gamma_b_s_per_rad=0.9, stick_band_rad_s=0.1,
    noise_intensity=15.0, rock_speed_rad_s=10.0, alpha_per_s=0.03, beta_s=0.03, dt_s=0.002)


def _dense(a: Tri) -> Arr:
    return np.diag(a[0]) + np.diag(a[1], 1) + np.diag(a[1], -1)


def _tri_mul(a: Tri, x: Arr) -> Arr:
    """Tridiag::mul_vec on [n, S] columns, same operation order."""
    s = a[0][:, None] * x
    s[1:] += a[1][:, None] * x[:-1]
    s[:-1] += a[1][:, None] * x[1:]
    return s


def _factor(a: Tri) -> tuple[Arr, Arr]:
    """TridiagFactor::new -> (l, dinv): forward y_j -= l_j y_{j-1}, back (y_j - off_j x_{j+1}) dinv_j."""
    d, o = a
    low, dinv, p = np.zeros(len(d)), np.zeros(len(d)), float(d[0])  # low: the factor's l
    dinv[0] = 1.0 / p
    for j in range(1, len(d)):
        low[j] = o[j - 1] / p
        p = d[j] - low[j] * o[j - 1]
        dinv[j] = 1.0 / p
    return low, dinv


def _solve(a: Tri, b: Arr) -> Arr:
    """Tridiag::solve (Thomas) on [n, S] columns."""
    (low, dinv), y, n = _factor(a), b.copy(), len(b)
    for j in range(1, n):
        y[j] -= low[j] * y[j - 1]
    y[n - 1] *= dinv[n - 1]
    for j in range(n - 2, -1, -1):
        y[j] = (y[j] - a[1][j] * y[j + 1]) * dinv[j]
    return y


@dataclass
class Model:
    """sim.rs `Integrator`: M, K, C; Bm = M - dt/2 C, Bk = -dt K; Thomas factor (fl, foff,
    fdinv) of A = M + dt/2 C; g = dt dinv_bit; top-element stiffness; omega_max; constants c."""
    n: int; dt: float; g: float; top_k: float; omega_max: float
    mass: Tri; stiff: Tri; damp: Tri; bm: Tri; bk: Tri
    fl: Arr; foff: Arr; fdinv: Arr
    c: dict[str, float]


def build(params: dict[str, Any] | None = None) -> Model:
    """Assemble the clamped FE string and precompute the step (Integrator::new)."""
    if unknown := set(params or {}) - set(PAPER):
        raise KeyError(f"unknown parameters {sorted(unknown)}")
    p = {**PAPER, **(params or {})}
    els: list[tuple[float, float, float]] = []          # (le, GJ, rho J) per element
    for L, od, id_, ne, *rest in p["sections"]:
        rho, G = rest or (p["density_kg_m3"], p["shear_modulus_pa"])
        od2, id2 = od * od, id_ * id_
        j = math.pi / 32.0 * (od2 * od2 - id2 * id2)    # Rust powi(4) = (x*x)*(x*x)
        els += [(L / ne, G * j, rho * j)] * int(ne)
    n = len(els)
    md, mo, kd, ko = np.zeros(n + 1), np.zeros(n), np.zeros(n + 1), np.zeros(n)
    for e, (le, gj, rj) in enumerate(els):              # assemble_free, same accumulation order
        ke, me = gj / le, rj * le / 6.0
        kd[e] += ke; kd[e + 1] += ke; ko[e] -= ke
        md[e] += 2.0 * me; md[e + 1] += 2.0 * me; mo[e] += me
    md[n] += p["tip_inertia_kg_m2"]
    M, K = (md[1:], mo[1:]), (kd[1:], ko[1:])           # clamp the top node
    dt, al, be = p["dt_s"], p["alpha_per_s"], p["beta_s"]
    C: Tri = tuple(al * x + be * y for x, y in zip(M, K))  # type: ignore[assignment]
    A: Tri = tuple(x + 0.5 * dt * y for x, y in zip(M, C))  # type: ignore[assignment]
    Bm: Tri = tuple(x + (-0.5 * dt) * y for x, y in zip(M, C))  # type: ignore[assignment]
    Bk: Tri = tuple(-dt * x + 0.0 * x for x in K)       # type: ignore[assignment]
    fl, fdinv = _factor(A)
    Li = np.linalg.inv(np.linalg.cholesky(_dense(M)))   # K phi = w^2 M phi, as modes_clamped
    w_max = math.sqrt(max(np.linalg.eigvalsh(Li @ _dense(K) @ Li.T).max(), 0.0))
    if not dt < 2.0 / w_max:
        raise ValueError(f"dt_s = {dt} is unstable: needs dt < 2/omega_max = {2.0 / w_max:.6e} s")
    wr = p["wob_n"] * p["bit_radius_m"]
    c = dict(omega=p["rock_speed_rad_s"], a=p["cutting_torque_nm"], b=p["cutting_ripple_nm"],
             n_omega=p["n_cutters"] * p["rock_speed_rad_s"], wr_mu1=wr * p["mu_static"],
             wr_cb=wr * p["mu_cb"], wr_d=wr * (p["mu_sb"] - p["mu_cb"]),
             gamma=p["gamma_b_s_per_rad"], band=p["stick_band_rad_s"],
             noise_amp=math.sqrt(2.0 * math.pi * p["noise_intensity"] / dt))
    return Model(n, dt, dt * fdinv[-1], els[0][1] / els[0][0], w_max, M, K, C, Bm, Bk,
                 fl, A[1].copy(), fdinv, c)


def simulate_batch(model: Model, n_samples: int, n_steps: int, seed: int, law: str = "paper",
                   record_every: int = 1, libm_exp: bool = False) -> dict[str, Arr]:
    """n_samples paths from rest, stepped like sim.rs `simulate`: n_steps + 1 advances
    (step i at t_i = i dt), recorded at i = 0, k, 2k, ... <= n_steps. Returns t [n_rec];
    q_bit, u, torque [n_rec, n_samples] (q_i, u_i = omega - v_{i-1/2}, T_i); the final
    q, v [n_dofs, n_samples]. Speed (NumPy 2.x): every operand is a full-shape array (a
    Python scalar or a broadcast costs up to 2x per call), out is positional, and no call
    writes into its own input (with one sample an in-place call is ~3x slower)."""
    if law not in ("paper", "karnopp") or min(record_every, n_samples) < 1 or n_steps < 0:
        raise ValueError("law must be 'paper' or 'karnopp'; record_every, n_samples >= 1")
    m, c, ns, k = model, model.c, int(n_samples), int(record_every)
    n, nb, dt, karnopp = m.n, m.n - 1, m.dt, law == "karnopp"
    mul, add, sub, cpy, sign, le = np.multiply, np.add, np.subtract, np.copyto, np.sign, np.less_equal
    full = lambda x: np.full(ns, float(x))
    cols = lambda x: np.repeat(np.asarray(x, float)[:, None], ns, axis=1)   # [len(x), ns]
    q, v, y, s, s0, w = (np.zeros((n, ns)) for _ in range(6))
    lo, up, l0, w1 = (np.zeros((n - 1, ns)) for _ in range(4))
    z, oth, u, au, sg, t1, tq, vf, hold, vk, ta, tb, ex, e2 = (np.zeros(ns) for _ in range(14))
    stick, stuck, cross, cr2, hok = (np.zeros(ns, bool) for _ in range(5))
    om, neg_gam, wr_d, wr_cb, band, g_, wr_mu1, zero, amp_a, dinv_b = map(full, (
        c["omega"], -c["gamma"], c["wr_d"], c["wr_cb"], c["band"], m.g, c["wr_mu1"], 0.0,
        c["noise_amp"], m.fdinv[-1]))
    bmd, bkd, bmo, bko, dt_a = cols(m.bm[0]), cols(m.bk[0]), cols(m.bm[1]), cols(m.bk[1]), cols([dt] * n)
    fwd = list(zip(y[:-1], cols(m.fl[1:]), lo, s[1:], y[1:], list(up[1:]) + [None]))
    last = fwd.pop() if fwd else None                     # row nb has no upper neighbour
    back = list(zip(v[-2::-1], v[:0:-1], cols(m.foff[::-1]), y[-2::-1], cols(m.fdinv[-2::-1])))
    qb, vb, yb = q[nb], v[nb], y[nb]                      # bit rows (views)
    rng, amp, a, b, n_om = np.random.default_rng(seed), c["noise_amp"], c["a"], c["b"], c["n_omega"]
    n_rec = n_steps // k + 1
    rq, ru, rt = (np.empty((n_rec, ns)) for _ in range(3))

    def kinetic(dirn: Arr, out: Arr) -> None:             # dir (wr_cb + wr_d exp(-gamma |u|))
        mul(au, neg_gam, ex)
        if libm_exp:
            e2[:] = [math.exp(x) for x in ex.tolist()]
        else:
            np.exp(ex, e2)
        mul(e2, wr_d, ex); add(ex, wr_cb, e2); mul(dirn, e2, out)

    for i in range(n_steps + 1):
        if rec := i % k == 0:
            cpy(rq[i // k], qb)
        t0 = a + b * math.sin(n_om * (i * dt))           # a + b sin(N omega t_i)
        if amp > 0.0:                                     # + sqrt(2 pi S / dt) N(0, 1)
            rng.standard_normal(out=z); mul(z, amp_a, ta); tb.fill(t0); add(tb, ta, oth)
        else:
            oth.fill(t0)
        sub(om, vb, u); np.abs(u, au)
        if i == 0:  # v_{-1/2} = v0 - dt/2 M^-1 (T_0 e_bit - C v0 - K q0), T_0 kinetic at u_0
            sign(u, sg); kinetic(sg, t1); add(oth, t1, vk)   # vk = T_0 ("forced")
            rhs = -_tri_mul(m.stiff, q) - _tri_mul(m.damp, v)
            rhs[nb] += vk
            v -= 0.5 * dt * _solve(m.mass, rhs)
        # right-hand side Bm v + Bk q fused with the forward sweep, top to bit
        mul(v, bmd, s0); mul(q, bkd, w); add(s0, w, s)
        if n > 1:
            mul(v[:-1], bmo, l0); mul(q[:-1], bko, w1); add(l0, w1, lo)
            mul(v[1:], bmo, l0); mul(q[1:], bko, w1); add(l0, w1, up)
            add(s[0], up[0], y[0])
        else:
            cpy(y[0], s[0])
        for yp, lj, loj, sj, yj, upj in fwd:              # y_j = (s_j + (lo_j - l_j y_{j-1})) + up_j
            mul(yp, lj, ta); sub(loj, ta, tb); add(sj, tb, ta); add(ta, upj, yj)
        if last:
            yp, lj, loj, sj, yj, _ = last
            mul(yp, lj, ta); sub(loj, ta, tb); add(sj, tb, yj)
        mul(yb, dinv_b, vf)                               # bit velocity under zero bit torque
        if i == 0:                                        # t1 = forced - other, as in Rust
            sub(vk, oth, t1); mul(vk, g_, ta); add(vf, ta, vb); stick.fill(False)
        elif not karnopp:                                 # paper: W r mu1 inside |u| <= e
            le(au, band, stick); sign(u, sg); kinetic(sg, t1)
            cpy(t1, wr_mu1, where=stick); add(oth, t1, ta); mul(ta, g_, tb); add(vf, tb, vb)
        else:                                             # Karnopp: hold torque gives u_{i+1/2} = 0
            sub(om, vf, ta); np.divide(ta, g_, tb); sub(tb, oth, hold)
            sign(u, sg); sign(hold, ta); np.equal(u, zero, cross); cpy(sg, ta, where=cross)
            kinetic(sg, t1); add(oth, t1, ta); mul(ta, g_, tb); add(vf, tb, vk)
            sub(om, vk, ta); mul(ta, u, tb); le(tb, zero, cross)          # u would cross 0
            np.abs(hold, ta); le(ta, wr_mu1, hok)
            np.logical_or(stuck, cross, cr2); np.logical_and(hok, cr2, stick)
            cpy(t1, hold, where=stick); cpy(vk, om, where=stick); cpy(vb, vk)
        add(oth, t1, tq)
        cpy(stuck, stick)
        for vj, vn, oj, yj, dj in back:                   # v_j = (y_j - off_j v_{j+1}) dinv_j
            mul(vn, oj, ta); sub(yj, ta, tb); mul(tb, dj, vj)
        mul(v, dt_a, w); add(q, w, q)                     # q_{i+1} = q_i + dt v_{i+1/2}
        if rec:
            cpy(ru[i // k], u); cpy(rt[i // k], tq)
    if (bad := ~np.isfinite(rq).all(axis=1)).any():
        raise FloatingPointError(f"diverged at t = {np.argmax(bad) * k * dt} s")
    return dict(t=np.arange(n_rec) * k * dt, q_bit=rq, u=ru, torque=rt, q=q, v=v)


def compare_with_deterministic(ref_q_bit: Arr, ref_u: Arr, params: dict[str, Any] | None = None,
                               law: str = "paper", record_every: int = 1,
                               ref_torque: Arr | None = None, rtol: float = 1e-9,
                               libm_exp: bool = True) -> dict[str, Any]:
    """Compare Rust `simulate` output (noise_intensity = 0 forced here, recorded every
    `record_every` steps from t = 0) with this model run on 2 samples. Errors are scaled
    by max|ref|; `first_bad_t`: first time a scaled error exceeds rtol (None: never)."""
    ref = {"q_bit": ref_q_bit, "u": ref_u, **({} if ref_torque is None else {"torque": ref_torque})}
    ref = {key: np.asarray(x, float).ravel() for key, x in ref.items()}
    m = build({**(params or {}), "noise_intensity": 0.0})
    r = simulate_batch(m, 2, (len(ref["u"]) - 1) * record_every, 0, law, record_every, libm_exp)
    out: dict[str, Any] = dict(samples_identical=bool(np.array_equal(r["u"][:, 0], r["u"][:, 1])))
    bad = np.zeros(len(ref["u"]), bool)
    for key, x in ref.items():
        err = np.abs(r[key][:, 0] - x) / max(float(np.abs(x).max()), 1e-300)
        out[f"max_rel_err_{key}"] = float(err.max())
        bad |= ~(err <= rtol)
    out["bitwise_identical"] = all(np.array_equal(r[key][:, 0], x) for key, x in ref.items())
    out["first_bad_t"] = float(r["t"][np.argmax(bad)]) if bad.any() else None
    out["ok"] = out["samples_identical"] and not bad.any()
    return out


def self_check() -> dict[str, Any]:
    """Checks without Rust (noise off); raises AssertionError on failure, returns figures."""
    res: dict[str, Any] = {}
    for law in ("paper", "karnopp"):
        m10 = build(dict(noise_intensity=0.0))
        r = simulate_batch(m10, 3, 15000, 7, law)          # 30 s at omega = 10, 3 samples
        u = r["u"][5000:]
        assert (r["u"] == r["u"][:, :1]).all(), "noise off: samples must be identical"
        ubar = 10.0 - np.diff(r["q_bit"][5000::25, 0]) / (25 * m10.dt)  # sim.rs indicator, m = 25
        stuck = np.mean(u[:, 0] == 0.0) if law == "karnopp" else np.mean(np.abs(ubar) <= 2.0)
        res[f"{law}_w10_stuck_fraction"], res[f"{law}_w10_max_u"] = float(stuck), float(u.max())
        assert stuck > 0.1 and u.max() > 15.0, f"{law}: no stick-slip at omega = 10"
        m35 = build(dict(noise_intensity=0.0, rock_speed_rad_s=35.0))
        u = simulate_batch(m35, 1, 30000, 7, law)["u"][:, 0]                # 60 s at omega = 35
        res[f"{law}_w35_min_u"], res[f"{law}_w35_late_mean_u"] = float(u.min()), float(u[-5000:].mean())
        assert u.min() > 1.0 and abs(u[-5000:].mean() - 35.0) < 0.5, f"{law}: stick at omega = 35"
    # Undamped, frictionless, constant bit torque a: the central difference conserves exactly
    # H_i = v'M v/2 + q_{i-1}'K q_i/2 - a (q_{i-1} + q_i)_bit/2 with v = v_{i-1/2}.
    a = 5e3
    me = build(dict(alpha_per_s=0.0, beta_s=0.0, wob_n=0.0, cutting_ripple_nm=0.0,
                    noise_intensity=0.0, cutting_torque_nm=a))
    M, K = _dense(me.mass), _dense(me.stiff)
    H = lambda qm, qi, vm: 0.5 * vm @ M @ vm + 0.5 * qm @ K @ qi - 0.5 * a * (qm[-1] + qi[-1])
    v0 = -0.5 * me.dt * np.linalg.solve(M, np.eye(me.n)[-1] * a)       # v_{-1/2}
    r = simulate_batch(me, 1, 20000, 0)
    q1, v1 = r["q"][:, 0], r["v"][:, 0]
    drift = abs(H(q1 - me.dt * v1, q1, v1) - H(-me.dt * v0, 0 * v0, v0)) / (a * np.abs(r["q_bit"]).max())
    res["energy_rel_drift"] = float(drift)
    assert drift < 1e-9, "discrete energy not conserved"
    try:
        build(dict(dt_s=0.004)); raise AssertionError("dt = 0.004 > 2/omega_max must be rejected")
    except ValueError:
        res["stability_limit_s"] = 2.0 / me.omega_max
    return res


def _rate(model: Model, ns: int, steps: int, law: str) -> tuple[float, float]:
    """Best of 3: (wall-clock, CPU-time) advances per second."""
    best = (0.0, 0.0)
    for _ in range(3):
        w0, c0 = time.perf_counter(), time.process_time()
        simulate_batch(model, ns, steps - 1, 1, law)       # `steps` advances
        best = (max(best[0], steps / (time.perf_counter() - w0)),
                max(best[1], steps / max(time.process_time() - c0, 1e-9)))
    return best


if __name__ == "__main__":
    mdl = build()
    print(f"numpy {np.__version__}, python {sys.version.split()[0]}, {mdl.n} DOFs, "
          f"dt = {mdl.dt} s < 2/omega_max = {2 / mdl.omega_max:.6f} s")
    for lw in ("paper", "karnopp"):
        n1 = max(int(2.0 * _rate(mdl, 1, 2000, lw)[0]), 1000)   # ~2 s worth of steps
        for ns, steps in ((1, n1), (200, 400)):
            wr, cr = _rate(mdl, ns, steps, lw)
            print(f"{lw:8s} {ns:4d} samples x {steps:6d} steps: {wr:8.0f} steps/s "
                  f"{wr * ns / 1e6:7.4f} M sample-steps/s (CPU-time: {cr * ns / 1e6:7.4f} M)")
    if "--no-check" not in sys.argv:
        print("self_check:", self_check())
