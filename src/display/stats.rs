//! Per-frame records and the statistics `dioptra run` prints and writes.

use crate::stats::median;
use serde::Serialize;

/// One presented frame. Times in ns on the pacer's clock.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct FrameRecord {
    pub index: u64,
    pub wake_ns: u64,
    /// Ready to hand over: the later of the end of its recording and
    /// submission and the end of the frame's GPU work (vkQueuePresentKHR
    /// is called `held_ms` after the submission).
    pub submit_ns: u64,
    /// Held after rendering so as not to be shown before its target
    /// refresh (`Pacer::earliest_handover_ns`), ms.
    pub held_ms: f64,
    /// When vkQueuePresentKHR returned (FIFO may hold it until a refresh).
    pub commit_ns: u64,
    /// When the frame's GPU work ended (its last timestamp on this clock),
    /// where the device could tell.
    pub gpu_end_ns: Option<u64>,
    pub target_ns: u64,
    /// Handed over after this, the frame surely missed its target.
    pub deadline_ns: u64,
    /// When the frame became visible (feedback or observed cadence).
    pub shown_ns: u64,
    /// Refreshes before this frame that showed the previous one again.
    pub missed: u32,
    /// Refreshes by which it was handed over after its deadline (rendering's part of `missed`).
    pub late_refreshes: u32,
    pub cpu_ms: f64,
    pub gpu_ms: f64,
    /// Refresh counts (from the first frame shown) of the target and of the
    /// refresh that showed it.
    pub target_refresh: u64,
    pub shown_refresh: u64,
    /// Sequential mode: the plane this frame showed.
    pub plane: Option<usize>,
    /// Whether `shown_ns` was observed (else predicted from the submit time).
    pub observed: bool,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary3 {
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

impl Summary3 {
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Summary3 {
                median: 0.0,
                p95: 0.0,
                max: 0.0,
            };
        }
        let mut s = v.to_vec();
        s.sort_by(|a, b| a.total_cmp(b));
        let p95 = s[((s.len() as f64 * 0.95).ceil() as usize).clamp(1, s.len()) - 1];
        Summary3 {
            median: median(s.iter().copied()),
            p95,
            max: *s.last().unwrap(),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct RunStats {
    pub frames: usize,
    /// Refreshes that showed the previous frame again.
    pub missed_frames: u64,
    /// Of those, the ones rendering caused (frames handed over after their deadline).
    pub missed_by_render: u64,
    /// Intervals over 1.1 periods (Granite's hitches): late frames, counted or not.
    pub hitches: usize,
    pub refresh_period_ms: f64,
    pub interval_ms: Summary3,
    /// Intervals between shown frames in refresh periods: "1", "2", "3", "4+".
    pub interval_histogram: std::collections::BTreeMap<String, usize>,
    pub cpu_ms: Summary3,
    pub gpu_ms: Summary3,
    pub feedback: super::pacer::Feedback,
    /// Sequential mode: frames shown at another refresh than the one they
    /// were rendered for, hence with another plane than the lens showed then.
    /// Later frames are planned from the refresh count observed, so the phase
    /// is restored; without timed presents (Weston) a frame can also land a
    /// refresh early, which this counts too.
    pub phase_slips: Option<u64>,
}

impl RunStats {
    pub fn new(
        frames: &[FrameRecord],
        period_ns: f64,
        feedback: super::pacer::Feedback,
        sequential: bool,
    ) -> Self {
        let intervals: Vec<f64> = frames
            .windows(2)
            .map(|w| (w[1].shown_ns.saturating_sub(w[0].shown_ns)) as f64 / 1e6)
            .collect();
        let period_ms = period_ns / 1e6;
        let mut hist = std::collections::BTreeMap::new();
        for k in ["1", "2", "3", "4+"] {
            hist.insert(k.to_string(), 0);
        }
        for &i in &intervals {
            let n = (i / period_ms).round().max(1.0) as usize;
            let key = if n >= 4 {
                "4+".to_string()
            } else {
                n.to_string()
            };
            *hist.entry(key).or_insert(0) += 1;
        }
        let missed: u64 = frames.iter().map(|f| f.missed as u64).sum();
        RunStats {
            frames: frames.len(),
            missed_frames: missed,
            missed_by_render: frames.iter().map(|f| f.late_refreshes as u64).sum(),
            hitches: intervals.iter().filter(|&&i| i > 1.1 * period_ms).count(),
            refresh_period_ms: period_ms,
            interval_ms: Summary3::of(&intervals),
            interval_histogram: hist,
            cpu_ms: Summary3::of(&frames.iter().map(|f| f.cpu_ms).collect::<Vec<_>>()),
            gpu_ms: Summary3::of(&frames.iter().map(|f| f.gpu_ms).collect::<Vec<_>>()),
            feedback,
            phase_slips: sequential.then(|| {
                frames
                    .iter()
                    .filter(|f| f.shown_refresh != f.target_refresh)
                    .count() as u64
            }),
        }
    }

    pub fn one_line(&self) -> String {
        format!(
            "{} frames, {} missed ({} by rendering), {} hitches; period {:.2} ms; interval median {:.2} p95 {:.2} max {:.2} ms; cpu median {:.2} ms, gpu median {:.2} ms",
            self.frames,
            self.missed_frames,
            self.missed_by_render,
            self.hitches,
            self.refresh_period_ms,
            self.interval_ms.median,
            self.interval_ms.p95,
            self.interval_ms.max,
            self.cpu_ms.median,
            self.gpu_ms.median
        )
    }
}
