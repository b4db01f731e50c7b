//! Symmetric tridiagonal matrices and their LDU factor (Thomas algorithm): the
//! form the FE matrices are assembled in ([`crate::model`]) and the time loop's
//! sweep is built from ([`crate::kernel::Sweep`]). A leaf: it depends on nothing
//! else in the crate.

use nalgebra::DMatrix;

/// A symmetric tridiagonal matrix: `diag[i] = A[i][i]`, `off[i] = A[i][i+1] = A[i+1][i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Tridiag {
    pub diag: Vec<f64>,
    pub off: Vec<f64>,
}

impl Tridiag {
    pub fn zeros(n: usize) -> Self {
        Tridiag { diag: vec![0.0; n], off: vec![0.0; n.saturating_sub(1)] }
    }
    pub fn len(&self) -> usize {
        self.diag.len()
    }
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }
    /// The matrix without its first row and column (the top DOF clamped).
    pub fn drop_first(&self) -> Self {
        Tridiag { diag: self.diag[1..].to_vec(), off: self.off[1..].to_vec() }
    }
    /// `a·self + b·other`.
    pub fn combine(&self, a: f64, other: &Tridiag, b: f64) -> Tridiag {
        Tridiag {
            diag: self.diag.iter().zip(&other.diag).map(|(x, y)| a * x + b * y).collect(),
            off: self.off.iter().zip(&other.off).map(|(x, y)| a * x + b * y).collect(),
        }
    }
    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        let n = self.len();
        (0..n)
            .map(|i| {
                let mut s = self.diag[i] * x[i];
                if i > 0 {
                    s += self.off[i - 1] * x[i - 1];
                }
                if i + 1 < n {
                    s += self.off[i] * x[i + 1];
                }
                s
            })
            .collect()
    }
    /// `xᵀ A y`.
    pub fn quad(&self, x: &[f64], y: &[f64]) -> f64 {
        self.mul_vec(y).iter().zip(x).map(|(a, b)| a * b).sum()
    }
    /// Solve `A x = b` by the Thomas algorithm (A must be diagonally dominant or SPD).
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let f = TridiagFactor::new(self);
        f.solve(b)
    }
    pub fn to_dense(&self) -> DMatrix<f64> {
        let n = self.len();
        let mut d = DMatrix::zeros(n, n);
        for i in 0..n {
            d[(i, i)] = self.diag[i];
            if i + 1 < n {
                d[(i, i + 1)] = self.off[i];
                d[(i + 1, i)] = self.off[i];
            }
        }
        d
    }
}

/// LDU factor of a symmetric tridiagonal matrix for repeated Thomas solves:
/// forward `y_j = b_j − l_j y_{j−1}`, back `x_j = (y_j − off_j x_{j+1})·dinv_j`.
#[derive(Clone, Debug)]
pub struct TridiagFactor {
    pub l: Vec<f64>,
    pub off: Vec<f64>,
    pub dinv: Vec<f64>,
}

impl TridiagFactor {
    pub fn new(a: &Tridiag) -> Self {
        let n = a.len();
        let mut l = vec![0.0; n];
        let mut dinv = vec![0.0; n];
        let mut d = a.diag[0];
        dinv[0] = 1.0 / d;
        for j in 1..n {
            l[j] = a.off[j - 1] / d;
            d = a.diag[j] - l[j] * a.off[j - 1];
            dinv[j] = 1.0 / d;
        }
        TridiagFactor { l, off: a.off.clone(), dinv }
    }
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let n = b.len();
        let mut y = b.to_vec();
        for j in 1..n {
            y[j] -= self.l[j] * y[j - 1];
        }
        y[n - 1] *= self.dinv[n - 1];
        for j in (0..n - 1).rev() {
            y[j] = (y[j] - self.off[j] * y[j + 1]) * self.dinv[j];
        }
        y
    }
}
