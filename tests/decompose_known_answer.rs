//! The decomposition's solver on problems whose optimum is known in closed
//! form, with its bounds active (issue 27, item 2).
//!
//! One plane and states focused on it: every blur is the identity
//! (`Plan::transfer` below half a pixel), the layer is drawn on the grid
//! itself, and the problem is min Σ_s w_s ‖x − t_s‖² over 0 ≤ x ≤ b. Its
//! minimiser, pixel by pixel, is clamp(Σ_s w_s t_s, 0, b) (the weights sum
//! to 1, the objective is separable and convex in each pixel), and its value
//! is Σ_s w_s mean((x* − t_s)²). Targets below 0 and above the bound put
//! both bounds to work. A second problem with a real blur checks what any
//! convex problem must show: the solver's error never rises, and a start at
//! the optimum stays there.

use dioptra::decompose::closed_form::{closed_form, MU};
use dioptra::decompose::operator::{transfers, Images, Operator};
use dioptra::decompose::{mse, solve};
use dioptra::sim::eye_stack::AngularGrid;
use dioptra::sim::frequency::Plan;
use dioptra::sim::resampler::Resampler;
use std::sync::Arc;

const W: usize = 24;
const H: usize = 16;

fn grid() -> AngularGrid {
    AngularGrid {
        width: W,
        height: H,
        arcmin_per_px: 1.0,
        left_rad: 0.0,
        top_rad: 0.0,
    }
}

/// A target spanning [-0.4, 1.4]: below 0, inside, above a bound of 0.8.
fn target(seed: usize, c: usize) -> Vec<f32> {
    (0..W * H)
        .map(|i| {
            let v = ((i * 7919 + seed * 104_729 + c * 31) % 1000) as f32 / 1000.0;
            -0.4 + 1.8 * v
        })
        .collect()
}

fn operator(planes_d: &[f64], states_d: &[f64], weights: &[f64], pupil_m: f64) -> Operator {
    let g = grid();
    let plan = Arc::new(Plan::new(W, H, 30.0));
    Operator {
        transfers: transfers(&plan, &g, pupil_m, planes_d, states_d),
        plan,
        grid: g,
        pupil_m,
        planes_d: planes_d.to_vec(),
        states_d: states_d.to_vec(),
        weights: weights.to_vec(),
        resamplers: planes_d.iter().map(|_| Resampler::identity(&g)).collect(),
        channels: 3,
    }
}

#[test]
fn one_plane_in_focus_is_the_clamped_weighted_mean() {
    let bound = 0.8f32;
    let weights = [0.25, 0.75];
    let op = operator(&[2.54], &[2.54, 2.54], &weights, 4e-3);
    let targets: Images = (0..2)
        .map(|s| (0..3).map(|c| target(s, c)).collect())
        .collect();
    let want: Vec<Vec<f32>> = (0..3)
        .map(|c| {
            (0..W * H)
                .map(|i| {
                    let m =
                        weights[0] * targets[0][c][i] as f64 + weights[1] * targets[1][c][i] as f64;
                    m.clamp(0.0, bound as f64) as f32
                })
                .collect()
        })
        .collect();
    // Both bounds are active somewhere, and the interior too.
    let flat: Vec<f32> = want.iter().flatten().copied().collect();
    assert!(flat.iter().any(|&v| v == 0.0) && flat.iter().any(|&v| v == bound));
    assert!(flat.iter().any(|&v| v > 0.0 && v < bound));
    let want_mse: f64 = (0..2)
        .map(|s| {
            let sq: f64 = (0..3)
                .flat_map(|c| (0..W * H).map(move |i| (c, i)))
                .map(|(c, i)| (want[c][i] as f64 - targets[s][c][i] as f64).powi(2))
                .sum();
            weights[s] * sq / (3 * W * H) as f64
        })
        .sum();

    let start: Images = vec![(0..3).map(|_| vec![0.5f32; W * H]).collect()];
    let (x, history) = solve(&op, &targets, start, &[bound], 8, |_, _| {});
    let worst = x[0]
        .iter()
        .zip(&want)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).abs()))
        .fold(0.0f32, f32::max);
    // f32 arithmetic through the FFT: a few units of 1e-7 of values near 1.
    assert!(
        worst < 1e-5,
        "largest difference from the closed form {worst}"
    );
    let got = history.last().unwrap().mse;
    assert!(
        (got - want_mse).abs() <= 1e-6 * want_mse,
        "error {got}, closed form {want_mse}"
    );
    // The start was not the answer: the solver moved.
    assert!(
        history[0].mse > 1.5 * want_mse,
        "{} vs {want_mse}",
        history[0].mse
    );

    // The closed form alone: with every OTF 1 its per-bin system is
    // (1 + MU) G = Σ_s w_s T_s, so it gives the weighted mean shrunk by
    // 1 / (1 + MU), clamped: within MU of the answer (values under 1.4),
    // f32 transforms aside.
    let start: Images = vec![(0..3).map(|_| vec![0.5f32; W * H]).collect()];
    let cf = closed_form(&op, &targets, &start, &[bound]);
    let worst = cf[0]
        .iter()
        .zip(&want)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).abs()))
        .fold(0.0f32, f32::max);
    assert!(
        worst <= (1.5 * MU) as f32 + 1e-5,
        "closed form off by {worst}"
    );
}

#[test]
fn a_blurred_problem_never_gets_worse_and_its_optimum_stays() {
    // Two planes, three states across them: real blurs (a few pixels).
    let op = operator(&[3.21, 1.87], &[3.0, 2.54, 2.0], &[0.3, 0.4, 0.3], 4e-3);
    let truth: Images = (0..2)
        .map(|p| {
            (0..3)
                .map(|c| {
                    target(10 + p, c)
                        .iter()
                        .map(|v| v.clamp(0.0, 1.0))
                        .collect()
                })
                .collect()
        })
        .collect();
    // Targets the truth makes: its error is 0, the optimum's value.
    let targets = op.forward(&truth);
    assert!(mse(&op.forward(&truth), &targets, &op.weights) == 0.0);
    let start: Images = (0..2)
        .map(|_| (0..3).map(|_| vec![0.5f32; W * H]).collect())
        .collect();
    let (_, history) = solve(&op, &targets, start, &[1.0, 1.0], 30, |_, _| {});
    for pair in history.windows(2) {
        assert!(
            pair[1].mse <= pair[0].mse,
            "error rose: {:?} -> {:?}",
            pair[0].mse,
            pair[1].mse
        );
    }
    assert!(
        history.last().unwrap().mse < 0.25 * history[0].mse,
        "{} -> {}",
        history[0].mse,
        history.last().unwrap().mse
    );
    // Started at the optimum, it stays (the projected step of a zero
    // gradient is the point itself).
    let (x, h) = solve(&op, &targets, truth.clone(), &[1.0, 1.0], 5, |_, _| {});
    assert!(
        h.iter().all(|r| r.mse < 1e-12),
        "{:?}",
        h.iter().map(|r| r.mse).collect::<Vec<_>>()
    );
    let moved = x
        .iter()
        .flatten()
        .zip(truth.iter().flatten())
        .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).abs()))
        .fold(0.0f32, f32::max);
    assert!(moved < 1e-5, "{moved}");
}
