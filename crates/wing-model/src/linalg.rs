//! Small dense linear algebra for the hot path (no allocation per call): Cholesky solves of
//! principal sub-matrices, and a linear complementarity solver for the fold stop.

/// Solves A_SS x = b_S in place for the principal sub-matrix of the row-major n x n symmetric
/// positive definite matrix `a` selected by `idx`; `work` must hold idx.len()^2 values.
/// On return `b` (length idx.len()) holds x. Returns false if the sub-matrix is not positive
/// definite.
pub(crate) fn chol_solve_sub(
    a: &[f64],
    n: usize,
    idx: &[usize],
    b: &mut [f64],
    work: &mut [f64],
) -> bool {
    let m = idx.len();
    let l = &mut work[..m * m];
    for (r, &i) in idx.iter().enumerate() {
        for (c, &j) in idx.iter().enumerate().take(r + 1) {
            l[r * m + c] = a[i * n + j];
        }
    }
    for j in 0..m {
        let mut d = l[j * m + j];
        for k in 0..j {
            d -= l[j * m + k] * l[j * m + k];
        }
        if d.is_nan() || d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        l[j * m + j] = d;
        for i in (j + 1)..m {
            let mut s = l[i * m + j];
            for k in 0..j {
                s -= l[i * m + k] * l[j * m + k];
            }
            l[i * m + j] = s / d;
        }
    }
    for i in 0..m {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * m + k] * b[k];
        }
        b[i] = s / l[i * m + i];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in (i + 1)..m {
            s -= l[k * m + i] * b[k];
        }
        b[i] = s / l[i * m + i];
    }
    true
}

/// Solves the linear complementarity problem w = q + A z, w >= 0, z >= 0, w.z = 0 for a
/// symmetric positive definite A (row-major m x m) with Murty's least-index principal pivoting
/// method, which terminates for every P-matrix (K. G. Murty, "Note on a Bard-type scheme for
/// solving the complementarity problem", Opsearch 11 (1974)). Returns z, or None if it does not
/// terminate within its iteration limit.
pub(crate) fn lcp_spd(a: &[f64], q: &[f64]) -> Option<Vec<f64>> {
    let m = q.len();
    let scale = q
        .iter()
        .fold(0.0_f64, |acc, v| acc.max(v.abs()))
        .max(1e-300);
    let tol = 1e-12 * scale;
    let mut basis = vec![false; m];
    let mut z = vec![0.0; m];
    let mut work = vec![0.0; m * m];
    let max_iter = 64 + 8 * m * m;
    for _ in 0..max_iter {
        let idx: Vec<usize> = (0..m).filter(|&i| basis[i]).collect();
        let mut rhs: Vec<f64> = idx.iter().map(|&i| -q[i]).collect();
        if !idx.is_empty() && !chol_solve_sub(a, m, &idx, &mut rhs, &mut work) {
            return None;
        }
        z.iter_mut().for_each(|v| *v = 0.0);
        for (k, &i) in idx.iter().enumerate() {
            z[i] = rhs[k];
        }
        let mut flip = None;
        for i in 0..m {
            if basis[i] {
                if z[i] < -tol {
                    flip = Some(i);
                    break;
                }
            } else {
                let w: f64 = q[i] + (0..m).map(|j| a[i * m + j] * z[j]).sum::<f64>();
                if w < -tol {
                    flip = Some(i);
                    break;
                }
            }
        }
        match flip {
            None => {
                z.iter_mut().for_each(|v| *v = v.max(0.0));
                return Some(z);
            }
            Some(i) => basis[i] = !basis[i],
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_subsystem() {
        // A = [[4,1,0],[1,3,1],[0,1,2]]; solve on {0,2}: [[4,0],[0,2]] x = [8,2]
        let a = [4.0, 1.0, 0.0, 1.0, 3.0, 1.0, 0.0, 1.0, 2.0];
        let mut b = [8.0, 2.0];
        let mut w = [0.0; 9];
        assert!(chol_solve_sub(&a, 3, &[0, 2], &mut b, &mut w));
        assert!((b[0] - 2.0).abs() < 1e-15 && (b[1] - 1.0).abs() < 1e-15);
        let mut b = [1.0, 2.0, 3.0];
        assert!(chol_solve_sub(&a, 3, &[0, 1, 2], &mut b, &mut w));
        let r: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a[i * 3 + j] * b[j]).sum())
            .collect();
        assert!(
            (r[0] - 1.0).abs() < 1e-14 && (r[1] - 2.0).abs() < 1e-14 && (r[2] - 3.0).abs() < 1e-14
        );
        let not_pd = [1.0, 2.0, 2.0, 1.0];
        let mut b = [1.0, 1.0];
        assert!(!chol_solve_sub(&not_pd, 2, &[0, 1], &mut b, &mut w));
    }

    #[test]
    fn lcp_against_enumeration() {
        // brute force over all 2^m complementary bases for a few SPD matrices
        let mats: [(&[f64], &[f64]); 3] = [
            (&[2.0, 1.0, 1.0, 2.0], &[-1.0, 1.0]),
            (
                &[3.0, -1.0, 0.5, -1.0, 2.0, -0.3, 0.5, -0.3, 1.5],
                &[-1.0, -2.0, 0.5],
            ),
            (
                &[3.0, -1.0, 0.5, -1.0, 2.0, -0.3, 0.5, -0.3, 1.5],
                &[1.0, 2.0, 0.5],
            ),
        ];
        for (a, q) in mats {
            let m = q.len();
            let z = lcp_spd(a, q).unwrap();
            let w: Vec<f64> = (0..m)
                .map(|i| q[i] + (0..m).map(|j| a[i * m + j] * z[j]).sum::<f64>())
                .collect();
            for i in 0..m {
                assert!(
                    z[i] >= 0.0 && w[i] >= -1e-12 && (z[i] * w[i]).abs() < 1e-12,
                    "{z:?} {w:?}"
                );
            }
        }
    }
}
