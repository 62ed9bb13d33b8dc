//! A homography from point correspondences by least squares (the direct
//! linear transform with h33 = 1, on coordinates normalised as Hartley
//! advises: centroid at the origin, mean distance √2), solved by the normal
//! equations with partial pivoting. For the near-identity, well-conditioned
//! maps of tile alignment that is as good as an SVD.

use glam::{DMat3, DVec2, DVec3};

/// The map taking points to their centroid and mean distance √2.
fn normaliser(p: &[DVec2]) -> DMat3 {
    let c = p.iter().copied().sum::<DVec2>() / p.len() as f64;
    let d = p.iter().map(|q| (*q - c).length()).sum::<f64>() / p.len() as f64;
    let s = if d > 0.0 { 2f64.sqrt() / d } else { 1.0 };
    DMat3::from_cols(
        DVec3::new(s, 0.0, 0.0),
        DVec3::new(0.0, s, 0.0),
        DVec3::new(-s * c.x, -s * c.y, 1.0),
    )
}

fn apply(m: &DMat3, p: DVec2) -> DVec2 {
    let q = *m * p.extend(1.0);
    DVec2::new(q.x / q.z, q.y / q.z)
}

/// Solves `a x = b` (n × n, row-major) by Gaussian elimination; None if singular.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..n {
            let f = a[r][col] / a[col][col];
            for c in col..n {
                a[r][c] -= f * a[col][c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

/// The homography H (H · (x, y, 1)) taking each `from` to its `to` in the
/// least-squares sense; None for fewer than 4 pairs or a degenerate set.
pub fn fit_homography(from: &[DVec2], to: &[DVec2]) -> Option<DMat3> {
    if from.len() < 4 || from.len() != to.len() {
        return None;
    }
    let (nf, nt) = (normaliser(from), normaliser(to));
    let mut ata = vec![vec![0.0; 8]; 8];
    let mut atb = vec![0.0; 8];
    for (p, q) in from.iter().zip(to) {
        let (p, q) = (apply(&nf, *p), apply(&nt, *q));
        let rows = [
            ([p.x, p.y, 1.0, 0.0, 0.0, 0.0, -q.x * p.x, -q.x * p.y], q.x),
            ([0.0, 0.0, 0.0, p.x, p.y, 1.0, -q.y * p.x, -q.y * p.y], q.y),
        ];
        for (r, b) in rows {
            for i in 0..8 {
                atb[i] += r[i] * b;
                for j in 0..8 {
                    ata[i][j] += r[i] * r[j];
                }
            }
        }
    }
    let h = solve(ata, atb)?;
    let hn = DMat3::from_cols(
        DVec3::new(h[0], h[3], h[6]),
        DVec3::new(h[1], h[4], h[7]),
        DVec3::new(h[2], h[5], 1.0),
    );
    let m = nt.inverse() * hn * nf;
    let m = m * (1.0 / m.z_axis.z);
    m.is_finite().then_some(m)
}

/// The point `m` takes `p` to.
pub fn map(m: &DMat3, p: DVec2) -> DVec2 {
    apply(m, p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_homography() {
        let truth = DMat3::from_cols(
            DVec3::new(1.01, 0.02, 2e-5),
            DVec3::new(-0.015, 0.99, -1e-5),
            DVec3::new(3.5, -2.0, 1.0),
        );
        let from: Vec<DVec2> = (0..5)
            .flat_map(|i| (0..4).map(move |j| DVec2::new(40.0 * i as f64, 30.0 * j as f64)))
            .collect();
        let to: Vec<DVec2> = from.iter().map(|p| map(&truth, *p)).collect();
        let m = fit_homography(&from, &to).unwrap();
        for p in &from {
            assert!((map(&m, *p) - map(&truth, *p)).length() < 1e-9);
        }
        assert!(fit_homography(&from[..3], &to[..3]).is_none());
    }
}
