//! Frame pacing: predict each frame's target refresh, start rendering as late
//! as the measured render time allows, and detect missed refreshes.
//!
//! After Monado's pacer (DESIGN.md section 5): the next present is predicted
//! from the last observed one plus whole refresh periods; a frame that lands
//! more than 0.5 ms after its target missed, and then rendering is given 4 %
//! more of the period. The period itself is estimated from observed intervals
//! (each divided by the number of refreshes it spans), starting from the
//! nominal rate, so the same logic serves present feedback, the cadence at
//! which presents return, or no feedback at all (nominal, re-anchored).
//!
//! The estimate is robust to a nominal rate that is simply wrong (Weston's
//! headless output reports 60 Hz and repaints every 25 ms): frames are never
//! shown faster than the display refreshes, so the lower quartile of recent
//! intervals is one period as long as a quarter of the frames are on time;
//! the period is the mean of the intervals within 25 % of it.

use crate::stats::median;
use std::collections::VecDeque;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Feedback {
    /// VK_KHR_present_wait: when each present was shown.
    PresentWait,
    /// VK_GOOGLE_display_timing: actual present times.
    DisplayTiming,
    /// The cadence at which the presentation engine hands images back.
    Cadence,
    /// Nothing observed: count nominal periods.
    Nominal,
}

#[derive(Clone, Copy, Debug)]
pub struct PacerConfig {
    pub nominal_period_ns: u64,
    /// A frame later than its target by more than this missed (Monado: 0.5 ms).
    pub miss_slack_ns: u64,
    /// Extra share of the period given to rendering after a miss (Monado: 4 %).
    pub margin_step: f64,
    /// Intervals kept for the period estimate.
    pub history: usize,
    /// Always finish this long before the target: vblanks jitter, and the
    /// compositor latches a little before it scans out.
    pub safety_ns: u64,
}

impl PacerConfig {
    pub fn new(nominal_period_ns: u64) -> Self {
        PacerConfig {
            nominal_period_ns,
            miss_slack_ns: 500_000,
            margin_step: 0.04,
            history: 64,
            safety_ns: 1_000_000,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FramePlan {
    pub index: u64,
    /// When to start rendering.
    pub wake_ns: u64,
    /// The refresh this frame is meant for.
    pub target_ns: u64,
    /// Refresh count of the target, from the first observed present.
    pub target_refresh: u64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameOutcome {
    /// Refreshes between the target and the one that showed the frame.
    pub missed: u32,
    /// Since the previous frame was shown.
    pub interval_ns: Option<u64>,
    /// Shown minus target (negative: early).
    pub late_ns: i64,
    /// Refresh count of the one that showed it.
    pub shown_refresh: u64,
}

pub struct Pacer {
    cfg: PacerConfig,
    period_ns: f64,
    /// Last observed present, and its refresh count.
    anchor: Option<(u64, u64)>,
    /// Recent render durations (wake to submit).
    render_ns: VecDeque<u64>,
    margin_ns: f64,
    intervals: VecDeque<f64>,
    next_index: u64,
    /// Refresh count of the last frame planned: each frame gets its own refresh.
    last_planned: Option<u64>,
    /// Whether the last frame's display time was observed.
    last_exact: bool,
}

impl Pacer {
    pub fn new(cfg: PacerConfig) -> Self {
        Pacer {
            cfg,
            period_ns: cfg.nominal_period_ns as f64,
            anchor: None,
            render_ns: VecDeque::new(),
            margin_ns: 0.0,
            intervals: VecDeque::new(),
            next_index: 0,
            last_planned: None,
            last_exact: false,
        }
    }

    pub fn period_ns(&self) -> f64 {
        self.period_ns
    }

    /// Budget for rendering: the slowest of the recent frames, ignoring
    /// one-off stalls (over 3x the median), plus the margin.
    pub fn budget_ns(&self) -> f64 {
        let m = median(self.render_ns.iter().map(|&v| v as f64));
        let slowest = self
            .render_ns
            .iter()
            .map(|&v| v as f64)
            .filter(|&v| v <= 3.0 * m)
            .fold(0.0, f64::max);
        slowest + self.margin_ns + self.cfg.safety_ns as f64
    }

    /// Plans the next frame at time `now`. A `probe` frame starts one period
    /// early, so that presenting it waits for the previous frame to be shown:
    /// on a FIFO queue that reports nothing else, that wait is the measurement.
    pub fn plan_probe(&mut self, now: u64, probe: bool) -> FramePlan {
        let mut plan = self.plan(now);
        if probe {
            plan.wake_ns = plan.wake_ns.saturating_sub(self.period_ns as u64).max(now);
        }
        plan
    }

    /// Plans the next frame at time `now`.
    pub fn plan(&mut self, now: u64) -> FramePlan {
        let index = self.next_index;
        self.next_index += 1;
        let budget = self.budget_ns();
        match self.anchor {
            None => FramePlan {
                index,
                wake_ns: now,
                target_ns: now + budget as u64,
                target_refresh: 0,
            },
            Some((at, refresh)) => {
                // The first refresh after the anchor that a frame started now can make.
                let ready = now as f64 + budget;
                let mut k = (((ready - at as f64) / self.period_ns).ceil()).max(1.0) as u64;
                // Frames already queued hold the refreshes up to the last planned one.
                if let Some(last) = self.last_planned {
                    k = k.max((last + 1).saturating_sub(refresh));
                }
                self.last_planned = Some(refresh + k);
                let target = at as f64 + k as f64 * self.period_ns;
                FramePlan {
                    index,
                    wake_ns: ((target - budget).max(now as f64)) as u64,
                    target_ns: target as u64,
                    target_refresh: refresh + k,
                }
            }
        }
    }

    /// The frame planned as `plan` was submitted at `submit_ns` and its display
    /// time was not observed: it was shown at its target if it was in time,
    /// else at the first refresh after it was submitted (by prediction).
    pub fn presented_unobserved(
        &mut self,
        plan: &FramePlan,
        render_ns: u64,
        submit_ns: u64,
    ) -> FrameOutcome {
        let target = plan.target_ns as f64;
        let late_by = submit_ns as f64 - target;
        let k = if late_by > 0.0 {
            (late_by / self.period_ns).ceil()
        } else {
            0.0
        };
        let shown = (target + k * self.period_ns) as u64;
        self.record_render(render_ns);
        let missed = k as u32;
        self.adjust_margin(missed);
        let shown_refresh = plan.target_refresh + k as u64;
        let interval = self.anchor.map(|(at, _)| shown.saturating_sub(at));
        self.anchor = Some((shown, shown_refresh));
        self.last_exact = false;
        FrameOutcome {
            missed,
            interval_ns: interval,
            late_ns: shown as i64 - plan.target_ns as i64,
            shown_refresh,
        }
    }

    fn record_render(&mut self, render_ns: u64) {
        self.render_ns.push_back(render_ns);
        if self.render_ns.len() > 8 {
            self.render_ns.pop_front();
        }
    }

    fn adjust_margin(&mut self, missed: u32) {
        if missed > 0 {
            self.margin_ns += self.cfg.margin_step * self.period_ns;
        } else {
            // On time: give the extra margin back slowly (1 % per frame).
            self.margin_ns *= 0.99;
        }
    }

    /// The frame planned as `plan` took `render_ns` to render and was shown at `shown_ns`.
    pub fn presented(&mut self, plan: &FramePlan, render_ns: u64, shown_ns: u64) -> FrameOutcome {
        self.record_render(render_ns);
        let late = shown_ns as i64 - plan.target_ns as i64;
        let (interval, shown_refresh) = match self.anchor {
            None => (None, 0),
            Some((at, refresh)) => {
                let interval = shown_ns.saturating_sub(at);
                // Only intervals between two observed frames measure the display.
                if interval > 0 && self.last_exact {
                    self.intervals.push_back(interval as f64);
                    if self.intervals.len() > self.cfg.history {
                        self.intervals.pop_front();
                    }
                    self.period_ns = self.estimate_period();
                }
                let n = ((interval as f64 / self.period_ns).round()).max(1.0);
                (Some(interval), refresh + n as u64)
            }
        };
        // Whole refreshes late. A frame a little late within the refresh it
        // was meant for made that refresh: the prediction's phase was off, and
        // the new anchor corrects it. (Monado's 0.5 ms rule holds when the
        // target is the true vblank, which feedback-poor presents cannot give.)
        let missed = if self.anchor.is_some() && late > self.cfg.miss_slack_ns as i64 {
            (late as f64 / self.period_ns).round() as u32
        } else {
            0
        };
        self.adjust_margin(missed);
        self.anchor = Some((shown_ns, shown_refresh));
        self.last_exact = true;
        FrameOutcome {
            missed,
            interval_ns: interval,
            late_ns: late,
            shown_refresh,
        }
    }
}

impl Pacer {
    fn estimate_period(&self) -> f64 {
        let mut v: Vec<f64> = self.intervals.iter().copied().collect();
        v.sort_by(|a, b| a.total_cmp(b));
        let q25 = v[v.len() / 4];
        let near: Vec<f64> = v
            .iter()
            .copied()
            .filter(|&i| (i - q25).abs() <= 0.25 * q25)
            .collect();
        near.iter().sum::<f64>() / near.len() as f64
    }
}
