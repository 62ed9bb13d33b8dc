//! The eye a figure is computed for, where one run holds one eye for every
//! figure (`dioptra study --optics`, `--eye-model`; `simulate atf-curves`):
//! the one place those figures meet the eye's optics.
//!
//! - **geometric** (the default): the blur disc, as every study before it;
//! - **wave**: the wave eye of `simulate stack --optics wave` for the focal
//!   stacks (`crate::sim::wave_grid`, the frequency engine), and the same
//!   eye in the same light for the apparent focal distance
//!   (`crate::sim::otf::ModelEye`, as `simulate atf --optics wave` computes
//!   it).
//!
//! The decomposition fits with the scoring eye, any eye: the study fits on
//! the CPU, whose solvers take an aberrated eye's complex OTF
//! (`crate::decompose::operator`). The study's `--optimal-gpu` timing is the
//! in-frame decomposition's (`crate::decompose::frame`, the disc's real
//! transfers), which no eye changes; the report names the fit's optics
//! ([`EyeOptics::fit_optics`]).

use super::otf::{apparent_focus_in, max_plane_defocus, Eye, ModelEye, WeightedPlanes};
use super::wave_grid::WaveEye;
use anyhow::Result;

#[derive(Clone, Debug, Default)]
pub enum EyeOptics {
    #[default]
    Geometric,
    Wave(Box<WaveEye>),
}

impl EyeOptics {
    /// `geometric` or `wave`.
    pub fn optics(&self) -> &'static str {
        match self {
            EyeOptics::Geometric => "geometric",
            EyeOptics::Wave(_) => "wave",
        }
    }

    /// The wave eye, None for geometric optics.
    pub fn wave(&self) -> Option<&WaveEye> {
        match self {
            EyeOptics::Geometric => None,
            EyeOptics::Wave(w) => Some(w),
        }
    }

    /// The eye's name as the report gives it (`geometric`, `ideal`, an eye
    /// file's `name`).
    pub fn name(&self) -> String {
        match self {
            EyeOptics::Geometric => "geometric".into(),
            EyeOptics::Wave(w) => w.model.name.clone(),
        }
    }

    /// What the scores include, as the simulator's runs print it.
    pub fn effects(&self) -> Vec<String> {
        match self {
            EyeOptics::Geometric => crate::sim::otf::geometric_effects(false, 555.0),
            EyeOptics::Wave(w) => w.effects.clone(),
        }
    }

    /// The wave eye the decomposition fits with: this one; None for the
    /// disc.
    pub fn fit_eye(&self) -> Option<&WaveEye> {
        self.wave()
    }

    /// The optics the decomposition fits with: `wave` for [`EyeOptics::fit_eye`],
    /// else `geometric`.
    pub fn fit_optics(&self) -> &'static str {
        match self.fit_eye() {
            Some(_) => "wave",
            None => "geometric",
        }
    }

    /// Whether |OTF| is even in defocus, so that a real object is seen
    /// sharpest where it is: the disc, and an aberration-free wave eye in
    /// light of the one wavelength its accommodation is stated at. Any
    /// aberration (spherical above all) or LCA breaks the symmetry.
    pub fn is_symmetric(&self) -> bool {
        match self {
            EyeOptics::Geometric => true,
            EyeOptics::Wave(w) => {
                !w.model.has_aberrations()
                    && w.light.samples.len() == 1
                    && w.light.samples[0].0 == w.reference_nm
            }
        }
    }

    /// Where this eye focuses a real `cpd` sinusoid at `target_d` (one plane
    /// there, weight 1): the reference an apparent focus is judged against,
    /// as Ravikumar, Akeley & Banks 2011 judged theirs. `target_d` itself for
    /// a symmetric eye ([`EyeOptics::is_symmetric`]); otherwise the peak over
    /// target ± 1 D. The typical eye's spherical aberration puts it 0.2 D
    /// farther than the target at 2–3 mm and 16 cpd (tests/typical_eye.rs).
    pub fn real_object_d(&self, pupil_mm: f64, cpd: f64, target_d: f64) -> Result<f64> {
        if self.is_symmetric() {
            return Ok(target_d);
        }
        let (plane, lo, hi) = real_object(target_d);
        self.apparent_d(pupil_mm, cpd, &plane, lo, hi)
    }

    /// The apparent focal distance (D) of a `cpd` sinusoid through `planes`,
    /// the peak of the retinal contrast over accommodation in [lo, hi], for
    /// a `pupil_mm` pupil.
    pub fn apparent_d(
        &self,
        pupil_mm: f64,
        cpd: f64,
        planes: &WeightedPlanes,
        lo: f64,
        hi: f64,
    ) -> Result<f64> {
        let eye = Eye::new(pupil_mm, cpd);
        Ok(match self {
            EyeOptics::Geometric => apparent_focus_in(&eye, planes, lo, hi)?.apparent_d,
            EyeOptics::Wave(w) => {
                ModelEye::new(&eye, &w.model, &w.light, w.reference_nm, planes, lo, hi)?
                    .apparent_focus_in(planes, lo, hi)?
                    .apparent_d
            }
        })
    }

    /// This eye at one pupil and frequency, built once for many searches
    /// whose plane defocus stays within `reach` diopters (an aberrated eye's
    /// chord integrals are the cost: `simulate atf-curves` builds one per
    /// frequency, not one per point).
    pub fn focuser(&self, pupil_mm: f64, cpd: f64, reach: f64) -> Result<Focuser> {
        let eye = Eye::new(pupil_mm, cpd);
        Ok(Focuser {
            symmetric: self.is_symmetric(),
            reach,
            optics: match self {
                EyeOptics::Geometric => FocusOptics::Disc(eye),
                EyeOptics::Wave(w) => FocusOptics::Model(ModelEye::with_reach(
                    &eye,
                    &w.model,
                    &w.light,
                    w.reference_nm,
                    reach,
                )?),
            },
        })
    }
}

/// One eye at one pupil and frequency ([`EyeOptics::focuser`]).
pub struct Focuser {
    symmetric: bool,
    reach: f64,
    optics: FocusOptics,
}

enum FocusOptics {
    Disc(Eye),
    Model(ModelEye),
}

impl Focuser {
    /// [`EyeOptics::apparent_d`] for this pupil and frequency; a search
    /// that asks for more defocus than the reach is refused.
    pub fn apparent_d(&self, planes: &WeightedPlanes, lo: f64, hi: f64) -> Result<f64> {
        let need = max_plane_defocus(planes, lo, hi);
        anyhow::ensure!(
            need <= self.reach + 1e-12,
            "a search needs {need} D of defocus, the eye was built for {} D",
            self.reach
        );
        Ok(match &self.optics {
            FocusOptics::Disc(eye) => apparent_focus_in(eye, planes, lo, hi)?.apparent_d,
            FocusOptics::Model(m) => m.apparent_focus_in(planes, lo, hi)?.apparent_d,
        })
    }

    /// [`EyeOptics::real_object_d`] for this pupil and frequency.
    pub fn real_object_d(&self, target_d: f64) -> Result<f64> {
        if self.symmetric {
            return Ok(target_d);
        }
        let (plane, lo, hi) = real_object(target_d);
        self.apparent_d(&plane, lo, hi)
    }
}

/// A real object at `target_d` and the range its focus is searched over.
fn real_object(target_d: f64) -> (WeightedPlanes, f64, f64) {
    (
        WeightedPlanes {
            diopters: vec![target_d],
            weights: vec![1.0],
        },
        (target_d - 1.0).max(0.0),
        target_d + 1.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optics::chromatic::Light;
    use crate::optics::eye_model::EyeModel;

    fn tent_at(target_d: f64) -> WeightedPlanes {
        // Between 2.54 and 1.87 D, linear in diopters.
        let t = (2.54 - target_d) / 0.67;
        WeightedPlanes {
            diopters: vec![2.54, 1.87],
            weights: vec![1.0 - t, t],
        }
    }

    #[test]
    fn each_optics_gives_its_own_simulators_answer() {
        let planes = tent_at(2.2);
        let (lo, hi) = (1.8, 2.6);
        let geometric = EyeOptics::Geometric
            .apparent_d(4.0, 8.0, &planes, lo, hi)
            .unwrap();
        let want = apparent_focus_in(&Eye::new(4.0, 8.0), &planes, lo, hi)
            .unwrap()
            .apparent_d;
        assert_eq!(geometric, want);
        let light = Light::monochromatic(555.0).unwrap();
        let wave = WaveEye::new(4.0, EyeModel::ideal(), light.clone(), 555.0).unwrap();
        let got = EyeOptics::Wave(Box::new(wave))
            .apparent_d(4.0, 8.0, &planes, lo, hi)
            .unwrap();
        let model = ModelEye::new(
            &Eye::new(4.0, 8.0),
            &EyeModel::ideal(),
            &light,
            555.0,
            &planes,
            lo,
            hi,
        )
        .unwrap();
        assert_eq!(
            got,
            model.apparent_focus_in(&planes, lo, hi).unwrap().apparent_d
        );
        // Not the same eye: wave optics moves the apparent focus at 8 cpd.
        assert!((got - geometric).abs() > 1e-4, "{got} vs {geometric}");
    }
}
