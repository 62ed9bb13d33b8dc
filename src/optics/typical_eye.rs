//! The built-in `typical` eye: the mean higher-order aberrations of a normal
//! population.
//!
//! The numbers are the sample means of the Indiana Aberration Study over a
//! 6 mm pupil: 200 cyclopleged, well-corrected eyes of 100 young adults
//! (Thibos, Hong, Bradley & Cheng 2002, J. Opt. Soc. Am. A 19:2329; the
//! statistics as published with Thibos, Bradley & Hong 2002, Ophthal.
//! Physiol. Opt. 22:427, and carried by ISETBio). `tools/ias-means.py` wrote
//! them, with the means at 3, 4.5 and 7.5 mm and every SD, into
//! `tests/data/eyes/ias-means.csv`; the tests hold this table to that file and
//! the 6 mm means, rescaled, to the means fitted at the smaller pupils.
//!
//! What the eye keeps and why:
//! - **third to seventh order, j = 6..35**, as measured: coma, trefoil,
//!   spherical aberration (j12, +0.094 µm, the one mean the paper found far
//!   from zero) and the rest;
//! - **not j = 0..5.** Piston and tilt move the image, not its quality.
//!   Defocus (j4) is the accommodation every figure varies, and astigmatism
//!   (j3, j5) is the sphero-cylindrical error a viewer's spectacles correct:
//!   the study's residuals of both come from a subjective refraction, not
//!   from the eye's optics (Thibos et al. 2002 found the residual defocus
//!   tracking spherical aberration, placed where acuity is best).
//!
//! The data files do not state the wavelength of measurement; the
//! coefficients are used as µm of wavefront at every wavelength, as for any
//! eye file (`eye_model.rs`, which builds the eye from this table), with the eye's LCA from `chromatic.rs` when the
//! light is polychromatic. Pupils over 6 mm are refused: the wavefront beyond
//! the measured disc is unknown.

/// The pupil the means are measured over (mm).
pub const TYPICAL_PUPIL_MM: f64 = 6.0;

/// (OSA/ANSI j, mean coefficient in µm) over a 6 mm pupil, j = 6..35.
pub const TYPICAL_6MM_UM: [(usize, f64); 30] = [
    (6, -0.02059551),
    (7, -0.0319371637),
    (8, 0.00169482992),
    (9, -0.00335407502),
    (10, -0.0171619654),
    (11, 0.00863925328),
    (12, 0.0941662649),
    (13, -0.00965817552),
    (14, -0.0106675701),
    (15, -0.00390326361),
    (16, 0.00735054179),
    (17, -0.00960742217),
    (18, 0.0019515915),
    (19, -0.00187216453),
    (20, -0.00169696751),
    (21, -0.000143866625),
    (22, -0.000747192413),
    (23, 0.00105771737),
    (24, -0.000664566639),
    (25, 0.000851720929),
    (26, 0.00942279262),
    (27, -0.000827979648),
    (28, 0.00199383662),
    (29, -0.000805539193),
    (30, -0.00228832546),
    (31, 0.000674603557),
    (32, 0.000539456886),
    (33, -8.36706229e-05),
    (34, -0.000475314743),
    (35, 0.000954514942),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_orders_three_to_seven_each_once() {
        let js: Vec<usize> = TYPICAL_6MM_UM.iter().map(|t| t.0).collect();
        assert_eq!(js, (6..=35).collect::<Vec<_>>());
        // Spherical aberration dominates the mean eye (Thibos et al. 2002).
        let sa = TYPICAL_6MM_UM[12 - 6].1;
        for &(j, c) in &TYPICAL_6MM_UM {
            assert!(j == 12 || c.abs() < sa / 2.0, "j{j} = {c} vs SA {sa}");
        }
    }
}
