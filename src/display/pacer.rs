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
}

impl PacerConfig {
    pub fn new(nominal_period_ns: u64) -> Self {
        PacerConfig {
            nominal_period_ns,
            miss_slack_ns: 500_000,
            margin_step: 0.04,
            history: 64,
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
    periods: VecDeque<f64>,
    next_index: u64,
}

impl Pacer {
    pub fn new(cfg: PacerConfig) -> Self {
        Pacer {
            cfg,
            period_ns: cfg.nominal_period_ns as f64,
            anchor: None,
            render_ns: VecDeque::new(),
            margin_ns: 0.0,
            periods: VecDeque::new(),
            next_index: 0,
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
        slowest + self.margin_ns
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
                let k = (((ready - at as f64) / self.period_ns).ceil()).max(1.0) as u64;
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

    /// The frame planned as `plan` took `render_ns` to render and was shown at `shown_ns`.
    pub fn presented(&mut self, plan: &FramePlan, render_ns: u64, shown_ns: u64) -> FrameOutcome {
        self.render_ns.push_back(render_ns);
        if self.render_ns.len() > 8 {
            self.render_ns.pop_front();
        }
        let late = shown_ns as i64 - plan.target_ns as i64;
        let (interval, shown_refresh) = match self.anchor {
            None => (None, 0),
            Some((at, refresh)) => {
                let interval = shown_ns.saturating_sub(at);
                let n = ((interval as f64 / self.period_ns).round()).max(1.0);
                self.periods.push_back(interval as f64 / n);
                if self.periods.len() > self.cfg.history {
                    self.periods.pop_front();
                }
                (Some(interval), refresh + n as u64)
            }
        };
        let missed = if self.anchor.is_some() && late > self.cfg.miss_slack_ns as i64 {
            ((late as f64 / self.period_ns).round() as u32).max(1)
        } else {
            0
        };
        if missed > 0 {
            self.margin_ns += self.cfg.margin_step * self.period_ns;
        }
        if !self.periods.is_empty() {
            self.period_ns = median(self.periods.iter().copied());
        }
        self.anchor = Some((shown_ns, shown_refresh));
        FrameOutcome {
            missed,
            interval_ns: interval,
            late_ns: late,
            shown_refresh,
        }
    }
}

pub fn median(v: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = v.collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}
