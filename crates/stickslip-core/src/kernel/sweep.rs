//! The shared central-difference sweep over a tridiagonal string and the
//! lane-block state it updates.

use crate::tridiag::{Tridiag, TridiagFactor};
use crate::Result;

/// One cache line of doubles.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct Line([f64; 8]);

/// `(q, v, y)` of a [`LaneState`], mutable.
pub type Parts<'a, const L: usize> = (&'a mut [[f64; L]], &'a mut [[f64; L]], &'a mut [[f64; L]]);

/// The string state of a block of `L` lanes: the twist `q`, the velocity `v`
/// and the sweep's scratch `y` of every DOF, `[f64; L]` per DOF, in one
/// 64-byte-aligned buffer. Aligned rows never split a cache line, and the three
/// arrays start 21 and 42 lines apart modulo 4 KiB, so that a store to one
/// never aliases a load from another in the store buffer (separately allocated
/// arrays of about 4 KiB each, as before, do).
#[derive(Clone, Debug)]
pub struct LaneState<const L: usize> {
    buf: Vec<Line>,
    n: usize,
    stride: usize,
}

impl<const L: usize> LaneState<L> {
    /// `n` DOFs at zero, allocated fallibly.
    pub fn try_new(n: usize, what: &str) -> Result<Self> {
        // each array padded so that the three start 21 and 42 lines (1344 and 2688 bytes)
        // apart modulo 4 KiB (64 lines): no pair ever shares its low 12 address bits
        let data = (n * L).div_ceil(8);
        let lines = data + (21 + 64 - data % 64) % 64;
        Ok(LaneState { buf: crate::try_vec(3 * lines, Line::default(), what)?, n, stride: 8 * lines })
    }

    /// The number of DOFs.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the string has no DOF (never, for a validated string).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    #[inline(always)]
    fn flat(&self) -> &[f64] {
        // SAFETY: `Line` is `repr(C)` around `[f64; 8]` (size 64, no padding)
        unsafe { std::slice::from_raw_parts(self.buf.as_ptr() as *const f64, self.buf.len() * 8) }
    }

    #[inline(always)]
    fn flat_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `flat`
        unsafe { std::slice::from_raw_parts_mut(self.buf.as_mut_ptr() as *mut f64, self.buf.len() * 8) }
    }

    #[inline(always)]
    fn part(&self, i: usize) -> &[[f64; L]] {
        let a = i * self.stride;
        self.flat()[a..a + self.n * L].as_chunks::<L>().0
    }

    /// q of every DOF (top to bit), rad.
    #[inline(always)]
    pub fn q(&self) -> &[[f64; L]] {
        self.part(0)
    }

    /// v of every DOF, rad/s.
    #[inline(always)]
    pub fn v(&self) -> &[[f64; L]] {
        self.part(1)
    }

    /// `(q, v, y)`, mutable.
    #[inline(always)]
    pub fn parts_mut(&mut self) -> Parts<'_, L> {
        let (n, stride) = (self.n, self.stride);
        let flat = self.flat_mut();
        let (q, rest) = flat.split_at_mut(stride);
        let (v, y) = rest.split_at_mut(stride);
        (q[..n * L].as_chunks_mut::<L>().0, v[..n * L].as_chunks_mut::<L>().0, y[..n * L].as_chunks_mut::<L>().0)
    }
}

/// One row of the fused step: the coefficients of row `j` of (M − Δt/2 C) and
/// (−Δt K) (previous, diagonal, next), the Thomas multiplier and the factor of
/// A = M + Δt/2 C (off-diagonal to the next row times the inverse pivot, inverse pivot).
#[derive(Clone, Copy, Debug, Default)]
struct Row {
    bm_p: f64,
    bk_p: f64,
    bm_d: f64,
    bk_d: f64,
    bm_n: f64,
    bk_n: f64,
    l: f64,
    off_dinv: f64,
    dinv: f64,
}

/// The central difference scheme of `M q̈ + C q̇ + K q = f` in velocity form,
/// `(M + Δt/2 C) v_{i+½} = (M − Δt/2 C) v_{i−½} − Δt K q_i + Δt f_i`,
/// `q_{i+1} = q_i + Δt v_{i+½}`, for a tridiagonal chain of DOFs whose last is the bit.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub n: usize,
    pub dt: f64,
    rows: Vec<Row>,
    /// bit velocity change per unit bit force over one step, `Δt/d_bit`
    pub g: f64,
}

impl Sweep {
    pub fn new(mass: &Tridiag, stiff: &Tridiag, damp: &Tridiag, dt: f64) -> Self {
        let n = mass.len();
        let a = mass.combine(1.0, damp, 0.5 * dt);
        let bm = mass.combine(1.0, damp, -0.5 * dt);
        let bk = stiff.combine(-dt, stiff, 0.0);
        let fa = TridiagFactor::new(&a);
        let rows = (0..n)
            .map(|j| Row {
                bm_p: if j > 0 { bm.off[j - 1] } else { 0.0 },
                bk_p: if j > 0 { bk.off[j - 1] } else { 0.0 },
                bm_d: bm.diag[j],
                bk_d: bk.diag[j],
                bm_n: if j + 1 < n { bm.off[j] } else { 0.0 },
                bk_n: if j + 1 < n { bk.off[j] } else { 0.0 },
                l: fa.l[j],
                off_dinv: if j + 1 < n { fa.off[j] * fa.dinv[j] } else { 0.0 },
                dinv: fa.dinv[j],
            })
            .collect();
        Sweep { n, dt, rows, g: dt * fa.dinv[n - 1] }
    }

    /// Fused right-hand side and forward elimination, top to bit, into `y`:
    /// `y_j = (Bm v)_j + (Bk q)_j − l_j y_{j−1}`, with `top_force` (already
    /// times nothing: a force, N·m) added to the first row's right-hand side.
    /// Returns the bit velocity under zero bit force, `v_free = y_bit · dinv_bit`.
    #[inline(always)]
    pub fn forward<const L: usize>(
        &self,
        q: &[[f64; L]],
        v: &[[f64; L]],
        y: &mut [[f64; L]],
        top_force: Option<&[f64; L]>,
    ) -> [f64; L] {
        let n = self.n;
        // slices of the known length n: the loops below carry no bounds checks
        let (rows, q, v, y) = (&self.rows[..n], &q[..n], &v[..n], &mut y[..n]);
        let zero = [0.0; L];
        let mut ym = zero;
        let (mut qm, mut vm) = (zero, zero);
        let (mut q0, mut v0) = (q[0], v[0]);
        let mut top = top_force;
        for j in 0..n {
            let c = &rows[j];
            let (qp, vp) = if j + 1 < n { (q[j + 1], v[j + 1]) } else { (zero, zero) };
            let mut r = [0.0; L];
            for k in 0..L {
                let mut s = c.bm_d * v0[k];
                s = c.bk_d.mul_add(q0[k], s);
                s = c.bm_p.mul_add(vm[k], s);
                s = c.bk_p.mul_add(qm[k], s);
                s = c.bm_n.mul_add(vp[k], s);
                s = c.bk_n.mul_add(qp[k], s);
                r[k] = (-c.l).mul_add(ym[k], s);
            }
            if let Some(f) = top.take() {
                for k in 0..L {
                    r[k] = self.dt.mul_add(f[k], r[k]);
                }
            }
            y[j] = r;
            ym = r;
            (qm, vm, q0, v0) = (q0, v0, qp, vp);
        }
        let d = rows[n - 1].dinv;
        let mut v_free = [0.0; L];
        for k in 0..L {
            v_free[k] = y[n - 1][k] * d;
        }
        v_free
    }

    /// Back substitution, bit to top, given the bit's new velocity; updates q and v.
    #[inline(always)]
    pub fn back<const L: usize>(&self, q: &mut [[f64; L]], v: &mut [[f64; L]], y: &[[f64; L]], vbit: [f64; L]) {
        let n = self.n;
        let nb = n - 1;
        let dt = self.dt;
        let (rows, q, v, y) = (&self.rows[..n], &mut q[..n], &mut v[..n], &y[..n]);
        v[nb] = vbit;
        for k in 0..L {
            q[nb][k] = dt.mul_add(vbit[k], q[nb][k]);
        }
        let mut xp = vbit;
        for j in (0..nb).rev() {
            let c = &rows[j];
            let yj = &y[j];
            let mut x = [0.0; L];
            for k in 0..L {
                // (y_j − off_j x_{j+1})·dinv_j, the product by dinv off the serial chain
                x[k] = (-c.off_dinv).mul_add(xp[k], yj[k] * c.dinv);
            }
            let qj = &mut q[j];
            for k in 0..L {
                qj[k] = dt.mul_add(x[k], qj[k]);
            }
            v[j] = x;
            xp = x;
        }
    }

    /// [`Sweep::back`] for 16 lanes in explicit AVX-512: two `__m512d` chains (LLVM splits
    /// the generic loop's 16 lanes into zmm + ymm + 2 × xmm pieces). The same operations per
    /// lane in the same order, so the same bits.
    ///
    /// # Safety
    /// The CPU must have AVX-512F and FMA; `L` must be 16.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    #[inline]
    pub unsafe fn back_avx512<const L: usize>(
        &self,
        q: &mut [[f64; L]],
        v: &mut [[f64; L]],
        y: &[[f64; L]],
        vbit: [f64; L],
    ) {
        use std::arch::x86_64::*;
        assert!(L == 16);
        let n = self.n;
        let nb = n - 1;
        let (rows, q, v, y) = (&self.rows[..n], &mut q[..n], &mut v[..n], &y[..n]);
        let dt = _mm512_set1_pd(self.dt);
        // SAFETY (every load and store below): rows of 16 doubles, read and written as two
        // halves of 8 at offsets 0 and 8 (unaligned accesses)
        unsafe {
            let mut xp = [_mm512_loadu_pd(vbit.as_ptr()), _mm512_loadu_pd(vbit.as_ptr().add(8))];
            for (h, x) in xp.iter().enumerate() {
                let o = 8 * h;
                _mm512_storeu_pd(v[nb].as_mut_ptr().add(o), *x);
                let qb = _mm512_loadu_pd(q[nb].as_ptr().add(o));
                _mm512_storeu_pd(q[nb].as_mut_ptr().add(o), _mm512_fmadd_pd(dt, *x, qb));
            }
            for j in (0..nb).rev() {
                let c = &rows[j];
                let (m_off, dinv) = (_mm512_set1_pd(-c.off_dinv), _mm512_set1_pd(c.dinv));
                for (h, xh) in xp.iter_mut().enumerate() {
                    let o = 8 * h;
                    let yj = _mm512_loadu_pd(y[j].as_ptr().add(o));
                    // (y_j − off_j x_{j+1})·dinv_j, as in `back`
                    let x = _mm512_fmadd_pd(m_off, *xh, _mm512_mul_pd(yj, dinv));
                    let qj = _mm512_loadu_pd(q[j].as_ptr().add(o));
                    _mm512_storeu_pd(q[j].as_mut_ptr().add(o), _mm512_fmadd_pd(dt, x, qj));
                    _mm512_storeu_pd(v[j].as_mut_ptr().add(o), x);
                    *xh = x;
                }
            }
        }
    }
}
