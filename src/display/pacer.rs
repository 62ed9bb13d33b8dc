//! Frame pacing: predict each frame's target refresh, start rendering as late
//! as the measured render time allows, and detect missed refreshes. Render
//! times run from wake-up to hand-over, the later of the commit and the end
//! of the frame's GPU work as its own timestamp gives it (docs/pacing.md).
//!
//! After Monado's pacer (docs/pacing.md): the next present is predicted
//! from the last observed one plus whole refresh periods; a frame that lands
//! more than 0.5 ms after its target missed, and then rendering is given 4 %
//! more of the period. The period itself is estimated from observed intervals
//! (each divided by the number of refreshes it spans), starting from the
//! nominal rate, so the same logic serves present feedback, the cadence at
//! which presents return, or no feedback at all (nominal, re-anchored).
//!
//! With exact feedback the pacer also learns the *deadline*: how long after
//! a refresh a frame may still be handed over and make the next one. A
//! compositor latches well before it reports a frame shown (Weston's
//! headless backend composes about 9 ms after a refresh and reports the
//! frame some 16 ms later), a bare display just before its vblank. The
//! deadline is bracketed: every frame that made the next refresh proves one
//! lower bound, every frame that missed it although handed over within the
//! period proves an upper bound, and the period itself is one. Frames aim at
//! the refresh itself until a frame misses, then at the latest recent
//! hand-over that made it (never closer than two margin steps to a miss,
//! and at worst right at the previous refresh, which is always safe on FIFO:
//! the present waits there), and now and then one probes halfway up the
//! bracket until it is narrower than two margin steps; from then on no
//! frame misses for the deadline's sake. Missed
//! refreshes are counted as the viewer sees them: refreshes that showed the
//! previous frame again.
//!
//! The estimate is robust to a nominal rate that is simply wrong (Weston's
//! headless output reports 60 Hz and repaints every 25 ms): see
//! `period_from_intervals`. `dioptra run` measures the period first (as
//! Psychtoolbox does), so that a scene slower than a period, which shows
//! only multiples of it, still counts its misses right.

use crate::stats::{median, percentile};
use std::collections::VecDeque;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Feedback {
    /// VK_KHR_present_wait: when each present was shown.
    PresentWait,
    /// VK_GOOGLE_display_timing: actual present times.
    DisplayTiming,
    /// The Wayland compositor's wp_presentation feedback: when each frame was shown.
    PresentationTime,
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
    /// The nominal period was measured on the display itself: refine it only
    /// with intervals within 10 % of it. (A scene slower than a period shows
    /// nothing but multiples of it, from which the period cannot be told.)
    pub measured: bool,
}

impl PacerConfig {
    pub fn new(nominal_period_ns: u64) -> Self {
        PacerConfig {
            nominal_period_ns,
            miss_slack_ns: 500_000,
            margin_step: 0.04,
            history: 64,
            safety_ns: 1_000_000,
            measured: false,
        }
    }

    /// For a period measured on the display (see `measured`).
    pub fn measured(period_ns: u64) -> Self {
        PacerConfig {
            measured: true,
            ..PacerConfig::new(period_ns)
        }
    }
}

/// The period from intervals between frames shown: frames are never shown
/// faster than the display refreshes, so the lower quartile is one period
/// as long as a quarter of them are on time; the period is the median of the
/// intervals within 10 % of it (a compositor restarting its cycle on a late
/// frame gives 1.2 to 1.5 periods, which must not pull it up). `None` from
/// no intervals.
pub fn period_from_intervals(intervals: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = intervals.iter().copied().filter(|i| *i > 0.0).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let q25 = v[v.len() / 4];
    Some(median(
        v.iter().copied().filter(|&i| (i - q25).abs() <= 0.1 * q25),
    ))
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
    /// A frame handed over after this surely misses its target (the upper
    /// end of the deadline bracket; frames aim earlier).
    pub deadline_ns: u64,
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
    /// Refreshes by which the hand-over missed the frame's deadline: the
    /// part of `missed` that rendering caused (the rest is the display's).
    pub late_refreshes: u32,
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
    /// Index of the frame that set the anchor.
    anchor_index: u64,
    /// Whether the last frame's display time was observed.
    last_exact: bool,
    /// The deadline bracket, as offsets after the previous refresh (see the
    /// module comment): latest hand-over that made the next refresh, earliest
    /// one within the period that missed it.
    /// (Hand-overs that made it: the recent ones, so that one the
    /// compositor happened to take late is forgotten.)
    deadline_hits: VecDeque<f64>,
    deadline_hi: Option<f64>,
    /// Frames on time since the last probe of the deadline.
    since_probe: u32,
    /// Whether any frame's display time was reported exactly.
    seen_exact: bool,
}

/// A frame whose median render time is this share of the period or more
/// starts as soon as it may (`Pacer::plan`).
pub const START_AT_ONCE_SHARE: f64 = 0.8;

/// Render times kept for the budget (`Pacer::budget_ns`).
pub const RENDER_HISTORY: usize = 64;

/// On-time frames between two probes of the deadline.
const PROBE_DEADLINE_EVERY: u32 = 4;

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
            anchor_index: 0,
            last_exact: false,
            deadline_hits: VecDeque::new(),
            deadline_hi: None,
            since_probe: 0,
            seen_exact: false,
        }
    }

    /// The bracket on the deadline (ns after a refresh), if measured: the
    /// latest recent hand-over that made its refresh, the earliest that did not.
    pub fn deadline_ns(&self) -> Option<(f64, f64)> {
        self.seen_exact.then(|| {
            let Some(hi) = self.deadline_hi.map(|hi| hi.min(self.period_ns)) else {
                // No frame has missed for lateness: assume the display takes
                // a frame until its refresh, until one proves otherwise.
                return (self.period_ns, self.period_ns);
            };
            // Never aim closer than two margin steps to a proven miss; with
            // no hit below that, aim at the previous refresh itself.
            let step = self.cfg.margin_step * self.period_ns;
            let lo = self
                .deadline_hits
                .iter()
                .copied()
                .filter(|&h| h <= hi - 2.0 * step)
                .fold(0.0, f64::max);
            (lo, hi)
        })
    }

    /// How long before its target refresh the next frame is to be handed
    /// over: the period less the deadline aimed at (a probe now and then).
    /// Zero without exact feedback, where nothing can be learnt.
    /// Also how long before the target the deadline surely is (the upper
    /// end of the bracket), by which lateness is judged.
    fn next_lead_ns(&mut self) -> (f64, f64) {
        let Some((lo, hi)) = self.deadline_ns() else {
            return (0.0, 0.0);
        };
        let step = self.cfg.margin_step * self.period_ns;
        let aim = if self.since_probe >= PROBE_DEADLINE_EVERY && hi - lo > 2.0 * step {
            self.since_probe = 0;
            0.5 * (lo + hi)
        } else {
            lo
        };
        (
            (self.period_ns - aim).max(0.0),
            (self.period_ns - hi).max(0.0),
        )
    }

    /// Whether the last frame's display time was reported by the display
    /// (else it was inferred, and probes are needed to measure it).
    pub fn exact(&self) -> bool {
        self.last_exact
    }

    pub fn period_ns(&self) -> f64 {
        self.period_ns
    }

    /// Budget for rendering, wake-up to hand-over: the slowest of the last
    /// `RENDER_HISTORY` frames (about their 98.5th percentile), ignoring
    /// one-off stalls (over twice the median), plus the margin. A budget
    /// from fewer frames (Monado keeps a handful) is exceeded by every
    /// frame slower than those few: where the GPU takes most of the period,
    /// one frame in eight or so, each a miss.
    pub fn budget_ns(&self) -> f64 {
        let m = median(self.render_ns.iter().map(|&v| v as f64));
        let slowest = self
            .render_ns
            .iter()
            .map(|&v| v as f64)
            .filter(|&v| v <= 2.0 * m)
            .fold(0.0, f64::max);
        slowest + self.margin_ns + self.cfg.safety_ns as f64
    }

    /// What a frame typically takes, wake-up to hand-over (the median of the
    /// recent ones): whether a frame started now can still make a refresh.
    fn expected_ns(&self) -> f64 {
        median(self.render_ns.iter().map(|&v| v as f64)) + self.cfg.safety_ns as f64
    }

    /// The earliest hand-over at which the frame planned as `plan` can no
    /// longer be shown before its target: past the deadline of the refresh
    /// before it, reckoned from the latest observed present (the phase may
    /// have moved since the plan). What a frame shows is decided for its
    /// target refresh (a trial's stimulus, an animation's moment), and FIFO
    /// shows a frame at the first refresh it makes: a frame planned to skip
    /// a refresh that it then makes after all, its render quicker than the
    /// typical one the plan assumed, would shorten a stimulus by a refresh
    /// and no miss count would say so. The deadline there is the bracket's
    /// upper end, or the latest hand-over seen to make a refresh where a
    /// compositor took one later than that, plus the safety margin for the
    /// display's jitter; the previous refresh itself before any miss. None
    /// without exact feedback (the phase is not known), or where the hold
    /// is already past.
    pub fn earliest_handover_ns(&self, plan: &FramePlan) -> Option<u64> {
        let (at, refresh) = self.anchor?;
        if !self.last_exact {
            return None;
        }
        let (_, hi) = self.deadline_ns()?;
        let latest_hit = self.deadline_hits.iter().copied().fold(hi, f64::max);
        let after = latest_hit.min(self.period_ns) + self.cfg.safety_ns as f64;
        // The refresh after which the one before the target takes its last frame.
        let before = plan.target_refresh as f64 - 2.0 - refresh as f64;
        let t = at as f64 + before * self.period_ns + after;
        (t > at as f64).then_some(t as u64)
    }

    /// A quick render, wake-up to hand-over: the lower quartile of the
    /// recent ones. A frame is planned for a refresh it makes this fast
    /// (one in four recent frames did): slower, it is shown a refresh late
    /// and counted as a miss; planned for the refresh after, it would be a
    /// miss for sure. Against a simulated compositor (tests/pacer.rs) the
    /// median missed up to 10 % more refreshes than FIFO alone, the lower
    /// quartile as many.
    fn quick_ns(&self) -> f64 {
        // NaN before any frame: then nothing is known to be given up.
        percentile(self.render_ns.iter().map(|&v| v as f64), 25.0).max(0.0)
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
        let (lead, sure_lead) = self.next_lead_ns();
        let render = self.budget_ns();
        let plan = match self.anchor {
            None => FramePlan {
                index,
                wake_ns: now,
                target_ns: now + (render + lead) as u64,
                target_refresh: 0,
                deadline_ns: now + (render + lead - sure_lead) as u64,
            },
            Some((at, refresh)) => {
                // The first refresh after the anchor that a frame started now
                // may still make: by the sure deadline, not the aim, and in
                // a quick time, not the budget (a frame already behind its
                // aim starts at once rather than give up a refresh it may
                // still make: it is held until that refresh cannot show it,
                // `earliest_handover_ns`, so giving one up is a sure miss).
                let ready = now as f64 + self.quick_ns() + sure_lead;
                let mut k = (((ready - at as f64) / self.period_ns).ceil()).max(1.0) as u64;
                // FIFO shows one frame a refresh: those in flight since the
                // anchor's frame hold the refreshes before this one. (Counted
                // by frames, not by their targets: a frame that missed its
                // target pushed every later one along.)
                let in_flight = index.saturating_sub(self.anchor_index + 1);
                k = k.max(in_flight + 1);
                let target = at as f64 + k as f64 * self.period_ns;
                let handover = (target - lead).max(now as f64 + render);
                // A frame that typically takes most of the period starts at
                // once, as FIFO alone would start it: waking later gains under
                // a fifth of a period, and a wake-up planned on a phase the
                // compositor has just left (Weston, idle for a refresh,
                // restarts its cycle 1.2 to 1.5 periods on) costs a refresh.
                let wake = match self.expected_ns() >= START_AT_ONCE_SHARE * self.period_ns {
                    true => now as f64,
                    false => handover - render,
                };
                FramePlan {
                    index,
                    wake_ns: wake as u64,
                    target_ns: target as u64,
                    target_refresh: refresh + k,
                    deadline_ns: (target - sure_lead).max(0.0) as u64,
                }
            }
        };
        log::debug!(
            "pacer: frame {index} for refresh {}: wake in {:.2} ms, hand over by {:.2} ms, \
             target in {:.2} ms (budget {:.2} ms, expected {:.2} ms, lead {:.2} ms, period {:.3} ms)",
            plan.target_refresh,
            plan.wake_ns.saturating_sub(now) as f64 / 1e6,
            plan.deadline_ns.saturating_sub(now) as f64 / 1e6,
            plan.target_ns.saturating_sub(now) as f64 / 1e6,
            render / 1e6,
            self.expected_ns() / 1e6,
            lead / 1e6,
            self.period_ns / 1e6
        );
        plan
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
        self.anchor_index = plan.index;
        self.last_exact = false;
        FrameOutcome {
            missed,
            interval_ns: interval,
            late_ns: shown as i64 - plan.target_ns as i64,
            shown_refresh,
            late_refreshes: missed,
        }
    }

    fn record_render(&mut self, render_ns: u64) {
        self.render_ns.push_back(render_ns);
        if self.render_ns.len() > RENDER_HISTORY {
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

    /// The frame planned as `plan` took `render_ns` to render, was handed to
    /// the presentation engine at `commit_ns` and shown at `shown_ns`.
    pub fn presented(
        &mut self,
        plan: &FramePlan,
        render_ns: u64,
        commit_ns: u64,
        shown_ns: u64,
    ) -> FrameOutcome {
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
        let late_by = if self.anchor.is_some() && late > self.cfg.miss_slack_ns as i64 {
            (late as f64 / self.period_ns).round() as u32
        } else {
            0
        };
        // Missed: refreshes that showed the previous frame again (Granite's
        // round(interval / period) - 1), when both frames were observed. A
        // frame planned for a later refresh (it could not make the next) or
        // one after a late frame (its target was planned on the old phase)
        // is then counted as what the viewer saw.
        let missed = match (self.anchor, self.last_exact) {
            (Some((_, refresh)), true) => (shown_refresh - refresh - 1) as u32,
            _ => late_by,
        };
        if let (Some((at, _)), true) = (self.anchor, self.last_exact) {
            self.learn_deadline(shown_ns - at, commit_ns, at);
        }
        // Rendering's part of the miss: refreshes between the previous
        // frame's and the first whose deadline (at its surest) was after
        // this frame's hand-over. A stall, or a scene slower than a period,
        // counts; a display that showed a frame handed over in time late
        // does not.
        let late_refreshes = match (self.anchor, self.last_exact) {
            (Some((at, _)), true) => {
                let deadline = at as f64
                    + self
                        .deadline_hi
                        .unwrap_or(self.period_ns)
                        .min(self.period_ns);
                if commit_ns as f64 > deadline {
                    ((commit_ns as f64 - deadline) / self.period_ns).ceil() as u32
                } else {
                    0
                }
            }
            _ => late_by,
        }
        .min(missed);
        self.seen_exact = true;
        // The margin is for rendering: misses while probing the deadline are not its.
        self.adjust_margin(late_refreshes);
        self.anchor = Some((shown_ns, shown_refresh));
        self.anchor_index = plan.index;
        self.last_exact = true;
        FrameOutcome {
            missed,
            interval_ns: interval,
            late_ns: late,
            shown_refresh,
            late_refreshes,
        }
    }
}

impl Pacer {
    /// Brackets the deadline with a frame handed over at `commit_ns` and
    /// shown `interval_ns` after the previous frame, shown at `prev_ns`.
    /// Only an interval of about one period is a hit: a compositor that
    /// went idle restarts its cycle on the late frame (Weston: 1.3 to 1.5
    /// periods), which rounds to one refresh but was late all the same.
    fn learn_deadline(&mut self, interval_ns: u64, commit_ns: u64, prev_ns: u64) {
        let x = commit_ns as f64 - prev_ns as f64;
        if (interval_ns as f64) < 1.2 * self.period_ns {
            self.deadline_hits.push_back(x);
            if self.deadline_hits.len() > self.cfg.history {
                self.deadline_hits.pop_front();
            }
            self.since_probe += 1;
        } else if (0.0..self.period_ns).contains(&x) {
            // Handed over within the period and still not shown at the next
            // refresh: too late (or the display skipped a refresh: then this
            // is merely cautious).
            self.deadline_hi = Some(self.deadline_hi.map_or(x, |hi| hi.min(x)));
            self.since_probe = 0;
        }
    }

    fn estimate_period(&self) -> f64 {
        let v: Vec<f64> = self.intervals.iter().copied().collect();
        if self.cfg.measured {
            let nominal = self.cfg.nominal_period_ns as f64;
            let near: Vec<f64> = v
                .into_iter()
                .filter(|&i| (i - nominal).abs() <= 0.1 * nominal)
                .collect();
            return if near.is_empty() {
                self.period_ns
            } else {
                median(near)
            };
        }
        period_from_intervals(&v).unwrap_or(self.period_ns)
    }
}
