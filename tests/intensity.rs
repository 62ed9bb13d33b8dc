//! Intensity constancy through gain, transfer function and 8-bit quantisation.
//!
//! The bound (derived in src/optics/intensity.rs): plane i's decoded light is
//! within (G_i / G_ref) * Delta_i / 2 of its target per pixel with nearest
//! quantisation, and within (G_i / G_ref) * Delta_i / 128 on the mean of one
//! 8x8 dither tile, where Delta_i is the luminance step of the code interval
//! holding the target. The near and far bounds add. 1e-12 absorbs f64 rounding.

use dioptra::calibration::Calibration;
use dioptra::optics::{PlaneEncoder, Quantisation, TransferFunction};

const SLACK: f64 = 1e-12;

fn radiances() -> Vec<f64> {
    let mut l: Vec<f64> = (0..=60)
        .map(|i| 10f64.powf(-6.0 + i as f64 * 0.1))
        .collect();
    l.extend((0..=100).map(|i| i as f64 / 100.0));
    l
}

fn weights() -> Vec<f64> {
    let mut w = vec![
        0.0, 1e-4, 1e-3, 0.005, 0.01, 0.02, 0.05, 0.1, 0.9, 0.95, 0.99, 0.999, 1.0,
    ];
    w.extend((1..40).map(|i| i as f64 / 40.0));
    w
}

fn with_quantisation(e: &PlaneEncoder, q: Quantisation) -> PlaneEncoder {
    PlaneEncoder {
        quantisation: q,
        ..e.clone()
    }
}

/// Encoder pairs (near, far): the prototype's near/mid gains (0.5, 0.25), and a
/// measured-style table against a gamma curve.
fn pairs() -> Vec<(String, PlaneEncoder, PlaneEncoder)> {
    let cal = Calibration::builtin();
    let mut out = vec![(
        "prototype near+mid".to_string(),
        cal.encoder(0),
        cal.encoder(1),
    )];
    // Photometer-like table: gamma 2.4 with a black level, sampled every 15 codes.
    let rows: Vec<(f64, f64)> = (0..=17)
        .map(|i| {
            let c = (i * 15) as f64;
            (c, 0.4 + 180.0 * (c / 255.0).powf(2.4))
        })
        .collect();
    let table = TransferFunction::from_table(&rows, 8).unwrap();
    let gamma = TransferFunction::gamma(2.2, 8).unwrap();
    out.push((
        "table+gamma".into(),
        PlaneEncoder::new(table, 0.3, 0.2, Quantisation::Dither),
        PlaneEncoder::new(gamma, 0.2, 0.2, Quantisation::Dither),
    ));
    out
}

#[test]
fn per_pixel_sum_within_quantisation_bound() {
    for (name, near, far) in pairs() {
        let (n, f) = (
            with_quantisation(&near, Quantisation::Nearest),
            with_quantisation(&far, Quantisation::Nearest),
        );
        for &l in &radiances() {
            for &w in &weights() {
                let got = n.decode(n.encode(l, w, 0, 0)) + f.decode(f.encode(l, 1.0 - w, 0, 0));
                let bound = n.error_bound(l, w) + f.error_bound(l, 1.0 - w);
                assert!(
                    (got - l).abs() <= bound + SLACK,
                    "{name}: L={l} w={w}: sum {got}, error {} > bound {bound}",
                    (got - l).abs()
                );
            }
        }
    }
}

/// Mean over one 8x8 dither tile of what a plane delivers.
fn tile_mean(e: &PlaneEncoder, l: f64, w: f64, x0: u32, y0: u32) -> f64 {
    let mut sum = 0.0;
    for y in 0..8 {
        for x in 0..8 {
            sum += e.decode(e.encode(l, w, x0 + x, y0 + y));
        }
    }
    sum / 64.0
}

#[test]
fn dither_tile_mean_within_bound_and_half_a_percent() {
    for (name, near, far) in pairs() {
        let (n, f) = (
            with_quantisation(&near, Quantisation::Dither),
            with_quantisation(&far, Quantisation::Dither),
        );
        for &l in &radiances() {
            for &w in &weights() {
                // The tiles of the two planes start at different monitor pixels.
                let got = tile_mean(&n, l, w, 548, 38) + tile_mean(&f, l, 1.0 - w, 439, 654);
                let err = (got - l).abs();
                let bound = n.error_bound(l, w) + f.error_bound(l, 1.0 - w);
                assert!(
                    err <= bound + SLACK,
                    "{name}: L={l} w={w}: error {err} > bound {bound}"
                );
                if l >= 1e-3 {
                    assert!(
                        err <= 0.005 * l,
                        "{name}: L={l} w={w}: {:.3} % off",
                        100.0 * err / l
                    );
                }
            }
        }
    }
}

#[test]
fn small_weights_need_dithering_at_8_bits() {
    // At w = 0.1 one 8-bit step is several per cent of the plane's light: the
    // undithered sum misses by more than 0.5 % somewhere, the dithered mean never.
    let cal = Calibration::builtin();
    let (near, far) = (cal.encoder(0), cal.encoder(1));
    let (nn, fnear) = (
        with_quantisation(&near, Quantisation::Nearest),
        with_quantisation(&far, Quantisation::Nearest),
    );
    let mut worst_nearest: f64 = 0.0;
    let mut worst_dither: f64 = 0.0;
    for i in 0..200 {
        let l = 0.02 + 0.98 * i as f64 / 199.0;
        for w in [0.02, 0.05, 0.1, 0.9, 0.95, 0.98] {
            let undithered =
                nn.decode(nn.encode(l, w, 0, 0)) + fnear.decode(fnear.encode(l, 1.0 - w, 0, 0));
            worst_nearest = worst_nearest.max((undithered - l).abs() / l);
            let dithered = tile_mean(&near, l, w, 0, 0) + tile_mean(&far, l, 1.0 - w, 0, 0);
            worst_dither = worst_dither.max((dithered - l).abs() / l);
        }
    }
    assert!(worst_nearest > 0.005, "nearest worst {worst_nearest}");
    assert!(worst_dither <= 0.005, "dither worst {worst_dither}");
    // The step the design notes quote: about 2.5 % of the plane's light at w = 0.1, gamma 2.2.
    let g = TransferFunction::gamma(2.2, 8).unwrap();
    let step = g.step_at(0.1) / 0.1;
    assert!(step > 0.015 && step < 0.035, "relative step at 0.1: {step}");
}

#[test]
fn black_nan_and_full_scale() {
    let cal = Calibration::builtin();
    for p in 0..3 {
        let e = cal.encoder(p);
        assert_eq!(e.encode(0.0, 1.0, 3, 5), 0);
        assert_eq!(e.encode(f64::NAN, 1.0, 3, 5), 0);
        assert_eq!(e.encode(1.0, f64::NAN, 3, 5), 0);
        assert_eq!(e.encode(-1.0, 1.0, 3, 5), 0);
        // The dimmest path reaches the top code at full radiance.
        if cal.planes[p].gain == cal.reference_gain() {
            assert_eq!(e.encode(1.0, 1.0, 0, 0), 255);
        } else {
            assert!(e.encode(1.0, 1.0, 0, 0) < 255);
        }
    }
}

#[test]
fn encoding_is_monotone_in_radiance() {
    let cal = Calibration::builtin();
    let e = with_quantisation(&cal.encoder(0), Quantisation::Nearest);
    let mut prev = 0;
    for i in 0..=10_000 {
        let c = e.encode(i as f64 / 10_000.0, 1.0, 0, 0);
        assert!(c >= prev);
        prev = c;
    }
}
