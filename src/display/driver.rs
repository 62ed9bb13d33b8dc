//! The frame loop, generic over the clock and the thing frames are shown on,
//! so tests drive the real pacer against a simulated display.

use super::clock::Clock;
use super::pacer::{FramePlan, Pacer};
use super::sequential::plane_for_refresh;
use super::stats::FrameRecord;
use anyhow::Result;

/// Something that renders a frame and shows it.
pub trait Presenter {
    /// Renders the frame (for `plane` in sequential mode); returns GPU ms
    /// (of the latest frame whose GPU work is known to have finished).
    fn render(&mut self, plan: &FramePlan, plane: Option<usize>) -> Result<f64>;
    /// When the GPU finished frame `index`'s work, on the pacer's clock,
    /// and the frame's GPU time, if known by now; never waits. None where
    /// the presenter cannot tell (then the frame counts as ready when
    /// `render` returned).
    fn gpu_done(&mut self, index: u64) -> Option<GpuDone> {
        let _ = index;
        None
    }
    /// What became known of earlier frames' display since the last call,
    /// without presenting and without waiting (the compositor's feedback
    /// that has arrived). None known where the presenter learns only by
    /// presenting.
    fn poll(&mut self) -> Result<Vec<Shown>> {
        Ok(Vec::new())
    }
    /// Submits it for presentation. Returns what became known by then of
    /// earlier frames (or this one), in presentation order: the compositor's
    /// feedback, or, without it, a FIFO queue on Wayland learns of frame n
    /// only when presenting frame n + 1, and only then if that present had to wait.
    fn present(&mut self, plan: &FramePlan) -> Result<Vec<Shown>>;
}

/// When a frame's GPU work ended (a timestamp after its last command,
/// mapped to the pacer's clock), and how long it ran.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpuDone {
    pub end_ns: u64,
    pub gpu_ms: f64,
}

/// What the presenter learnt of a frame's display.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shown {
    pub index: u64,
    /// When it was shown (observed), or when that became known (not observed).
    pub at_ns: u64,
    pub observed: bool,
}

/// While a frame is held before presenting, the display's feedback is read
/// this often.
const HOLD_POLL_NS: u64 = 1_000_000;

/// Start every this many frames one period early to measure the display
/// (see `Pacer::plan_probe`).
pub const PROBE_EVERY: u64 = 32;

pub struct DriveOptions {
    pub frames: u64,
    /// Sequential mode: this many planes, one per refresh.
    pub sequential_planes: Option<usize>,
}

struct Pending {
    plan: FramePlan,
    wake: u64,
    /// When `render` returned (the CPU's part done).
    submitted: u64,
    /// When the frame was presented: `submitted`, or later where the frame
    /// was held so as not to be shown before its target.
    presented: u64,
    /// When `present` returned (after any wait of FIFO's).
    commit: u64,
    gpu_ms: f64,
    plane: Option<usize>,
}

/// The frame loop's state: frames presented whose time is not known yet.
#[derive(Default)]
pub struct FrameLoop {
    pending: Vec<Pending>,
    next_index: u64,
    /// Start each frame at once, as fast as FIFO takes them (to measure the
    /// display's own cadence, or for a scene slower than a period anyway).
    pub unpaced: bool,
    /// The frame the last step handed over, and its plane (sequential mode).
    pub handed_over: Option<(FramePlan, Option<usize>)>,
}

impl FrameLoop {
    /// One frame: plan, wait until its wake-up, render, present. Returns the
    /// records of the frames whose display time became known.
    pub fn step(
        &mut self,
        pacer: &mut Pacer,
        clock: &dyn Clock,
        presenter: &mut dyn Presenter,
        sequential_planes: Option<usize>,
    ) -> Result<Vec<FrameRecord>> {
        // Probes measure a display that reports nothing; feedback makes them needless.
        let probe = !pacer.exact() && self.next_index % PROBE_EVERY == PROBE_EVERY - 1;
        self.next_index += 1;
        let plan = pacer.plan_probe(clock.now_ns(), probe);
        if !self.unpaced {
            clock.sleep_until_ns(plan.wake_ns);
        }
        let wake = clock.now_ns();
        let plane = sequential_planes.map(|n| plane_for_refresh(plan.target_refresh, n));
        let gpu_ms = presenter.render(&plan, plane)?;
        let submitted = clock.now_ns();
        let mut done = Vec::new();
        if !self.unpaced {
            // Held until it cannot make a refresh before its target, by the
            // phase the display reported last (re-read while held: a frame
            // shown meanwhile may move it).
            loop {
                let shown = presenter.poll()?;
                self.record(pacer, presenter, shown, &mut done);
                let now = clock.now_ns();
                match pacer.earliest_handover_ns(&plan) {
                    Some(t) if t > now => clock.sleep_until_ns(t.min(now + HOLD_POLL_NS)),
                    _ => break,
                }
            }
        }
        let presented = clock.now_ns();
        let shown = presenter.present(&plan)?;
        let commit = clock.now_ns();
        self.handed_over = Some((plan, plane));
        self.pending.push(Pending {
            plan,
            wake,
            submitted,
            presented,
            commit,
            gpu_ms,
            plane,
        });
        self.record(pacer, presenter, shown, &mut done);
        Ok(done)
    }

    /// The frames `shown` reports on (and those before them, shown
    /// unobserved), told to the pacer, as records into `done`.
    fn record(
        &mut self,
        pacer: &mut Pacer,
        presenter: &mut dyn Presenter,
        shown: Vec<Shown>,
        done: &mut Vec<FrameRecord>,
    ) {
        for fb in shown {
            // Earlier frames were shown too, unobserved.
            while let Some(pos) = self.pending.iter().position(|p| p.plan.index <= fb.index) {
                let p = self.pending.remove(pos);
                let observed = fb.observed && p.plan.index == fb.index;
                // Handed over when both the commit and the GPU's work are
                // done: the later of the two (a frame committed while the
                // GPU still ran it is not ready then).
                let gpu = presenter.gpu_done(p.plan.index);
                let handover = gpu.map_or(p.submitted, |g| g.end_ns.max(p.submitted));
                let outcome = if observed {
                    // Its render time ends at the hand-over; the deadline
                    // learns from when the compositor could first take it.
                    let taken = handover.max(p.presented);
                    pacer.presented(&p.plan, handover - p.wake, taken, fb.at_ns)
                } else {
                    pacer.presented_unobserved(&p.plan, handover - p.wake, handover)
                };
                let shown = (p.plan.target_ns as i64 + outcome.late_ns) as u64;
                done.push(FrameRecord {
                    index: p.plan.index,
                    wake_ns: p.wake,
                    submit_ns: handover,
                    commit_ns: p.commit,
                    gpu_end_ns: gpu.map(|g| g.end_ns),
                    target_ns: p.plan.target_ns,
                    deadline_ns: p.plan.deadline_ns,
                    shown_ns: shown,
                    missed: outcome.missed,
                    late_refreshes: outcome.late_refreshes,
                    target_refresh: p.plan.target_refresh,
                    shown_refresh: outcome.shown_refresh,
                    held_ms: (p.presented - p.submitted) as f64 / 1e6,
                    cpu_ms: (p.submitted - p.wake) as f64 / 1e6,
                    gpu_ms: gpu.map_or(p.gpu_ms, |g| g.gpu_ms),
                    plane: p.plane,
                    observed,
                });
            }
        }
    }

    /// Frames presented whose display time is still unknown.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }
}

/// Runs until `frames` frames have known display times; one record each.
pub fn drive(
    pacer: &mut Pacer,
    clock: &dyn Clock,
    presenter: &mut dyn Presenter,
    opts: &DriveOptions,
    mut on_frame: impl FnMut(&FrameRecord),
) -> Result<Vec<FrameRecord>> {
    let mut lp = FrameLoop::default();
    let mut records = Vec::with_capacity(opts.frames as usize);
    while (records.len() as u64) < opts.frames {
        for rec in lp.step(pacer, clock, presenter, opts.sequential_planes)? {
            if (records.len() as u64) < opts.frames {
                on_frame(&rec);
                records.push(rec);
            }
        }
    }
    Ok(records)
}
