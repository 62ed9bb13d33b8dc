//! `dioptra run --gpu-load PCT`: how long the busy pass runs so that a
//! frame's GPU time is PCT % of the refresh (the pass: src/passes/load_pass.rs).
//! Set from offscreen frames before the run, then retuned every
//! `RETUNE_EVERY` frames from the frames' own GPU time less the pass's, so
//! that the median frame keeps to the share while each frame keeps its own
//! variation (a pass retuned every frame would flatten it).

use crate::stats::median;

/// The load asked for and how it was made up, for the statistics.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GpuLoad {
    /// The share of the period asked for (%).
    pub share_pct: f64,
    pub period_ms: f64,
    /// The frame's own GPU time, measured before the run: scene to present
    /// offscreen, and the blit.
    pub base_ms: f64,
    pub blit_ms: f64,
    /// Added by the busy pass each frame (0 where the frame alone is over the share).
    pub spin_ms: f64,
    /// Times the spin was retuned from the run's own frames.
    pub retuned: u32,
}

/// Frames between two retunings of the spin.
pub const RETUNE_EVERY: usize = 32;

impl GpuLoad {
    /// From offscreen frame times `frames_ms` (ms) and a blit-only frame's `blit_ms`.
    pub fn new(share_pct: f64, period_ns: f64, frames_ms: &[f64], blit_ms: f64) -> Self {
        let base_ms = median(frames_ms.iter().copied());
        let period_ms = period_ns / 1e6;
        let spin_ms = (share_pct / 100.0 * period_ms - base_ms - blit_ms).max(0.0);
        GpuLoad {
            share_pct,
            period_ms,
            base_ms,
            blit_ms,
            spin_ms,
            retuned: 0,
        }
    }

    /// The spin from the run's frames: `natural_ms`, each frame's GPU time
    /// less its busy pass (the frame as it would be without the load).
    pub fn retune(&mut self, natural_ms: &[f64]) {
        if natural_ms.is_empty() {
            return;
        }
        self.base_ms = median(natural_ms.iter().copied());
        self.blit_ms = 0.0;
        self.spin_ms = (self.share_pct / 100.0 * self.period_ms - self.base_ms).max(0.0);
        self.retuned += 1;
    }

    /// The share a frame takes without the pass, where it is over the one asked for (%).
    pub fn over(&self) -> Option<f64> {
        let own = (self.base_ms + self.blit_ms) / self.period_ms * 100.0;
        (own > self.share_pct).then_some(own)
    }
}

/// `--gpu-load` is a share of the period in (0, 400] %.
pub fn check_share(pct: f64) -> Result<(), String> {
    if pct.is_finite() && pct > 0.0 && pct <= 400.0 {
        Ok(())
    } else {
        Err(format!(
            "--gpu-load: a share of the refresh in (0, 400] %, got {pct}"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spin_makes_up_the_rest_of_the_share() {
        // 25 ms period, 70 %: 17.5 ms, of which the frame takes 6 + 0.5.
        let l = GpuLoad::new(70.0, 25e6, &[5.0, 6.0, 7.0], 0.5);
        assert!((l.spin_ms - 11.0).abs() < 1e-9, "{l:?}");
        assert_eq!(l.over(), None);
        // A frame already over the share spins for nothing and says so.
        let l = GpuLoad::new(10.0, 25e6, &[6.0], 0.5);
        assert_eq!(l.spin_ms, 0.0);
        assert!((l.over().unwrap() - 26.0).abs() < 1e-9);
    }

    #[test]
    fn retuning_follows_the_frames_own_time() {
        let mut l = GpuLoad::new(80.0, 25e6, &[5.0], 0.0);
        assert!((l.spin_ms - 15.0).abs() < 1e-9);
        // The frames ran slower on screen than offscreen: less spin.
        l.retune(&[7.0, 8.0, 9.0]);
        assert!((l.spin_ms - 12.0).abs() < 1e-9, "{l:?}");
        assert_eq!(l.retuned, 1);
        l.retune(&[]);
        assert_eq!(l.retuned, 1, "nothing to retune from");
    }

    #[test]
    fn shares_out_of_range_are_refused() {
        for bad in [0.0, -5.0, 401.0, f64::NAN, f64::INFINITY] {
            assert!(check_share(bad).is_err(), "{bad}");
        }
        assert!(check_share(85.0).is_ok());
    }
}
