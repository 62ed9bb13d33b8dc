//! The pacer against a simulated display: jittered vblanks, a nominal rate
//! that is off, stalls in rendering and vblanks the display itself misses.

use dioptra::display::clock::Clock;
use dioptra::display::driver::{drive, DriveOptions, Presenter, Shown, PROBE_EVERY};
use dioptra::display::pacer::{FramePlan, Pacer, PacerConfig};
use dioptra::display::sequential::plane_for_refresh;
use std::cell::Cell;
use std::collections::{BTreeMap, BTreeSet};

struct SimClock(Cell<u64>);

impl Clock for SimClock {
    fn now_ns(&self) -> u64 {
        self.0.get()
    }
    fn sleep_until_ns(&self, t: u64) {
        if t > self.0.get() {
            self.0.set(t);
        }
    }
}

/// A FIFO display: vblank k at phase + k * period + jitter_k; a frame
/// submitted at t is shown at the first vblank at or after t that is not
/// skipped and not already used. Rendering takes `render_ns` plus any stall.
struct SimDisplay<'a> {
    clock: &'a SimClock,
    phase: u64,
    period: u64,
    jitter: u64,
    render_ns: u64,
    stalls: BTreeMap<u64, u64>,
    skipped: BTreeSet<u64>,
    last_vblank: Option<u64>,
    /// Vblank index that showed each frame.
    shown_at: Vec<u64>,
}

impl SimDisplay<'_> {
    fn vblank(&self, k: u64) -> u64 {
        // Deterministic jitter in [-jitter, +jitter].
        let h = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
        let j = (h % (2 * self.jitter + 1)) as i64 - self.jitter as i64;
        (self.phase as i64 + (k * self.period) as i64 + j) as u64
    }
}

/// Rendering takes `render_ns` plus any stall for the frame; GPU ms.
fn sim_render(
    clock: &SimClock,
    render_ns: u64,
    stalls: &BTreeMap<u64, u64>,
    plan: &FramePlan,
) -> f64 {
    let t = render_ns + stalls.get(&plan.index).copied().unwrap_or(0);
    clock.0.set(clock.0.get() + t);
    t as f64 / 1e6
}

impl Presenter for SimDisplay<'_> {
    fn render(&mut self, plan: &FramePlan, _plane: Option<usize>) -> anyhow::Result<f64> {
        Ok(sim_render(self.clock, self.render_ns, &self.stalls, plan))
    }
    fn present(&mut self, plan: &FramePlan) -> anyhow::Result<Vec<Shown>> {
        let submit = self.clock.now_ns();
        let mut k = self.last_vblank.map_or(0, |v| v + 1);
        while self.vblank(k) < submit || self.skipped.contains(&k) {
            k += 1;
        }
        self.last_vblank = Some(k);
        self.shown_at.push(k);
        let shown = self.vblank(k);
        // As with FIFO: the next image comes back once this one is shown.
        self.clock.0.set(shown);
        Ok(vec![Shown {
            index: plan.index,
            at_ns: shown,
            observed: true,
        }])
    }
}

const PERIOD: u64 = 16_666_667;

/// `frames` frames of the real frame loop against `presenter`.
fn run(
    presenter: &mut dyn Presenter,
    p: &mut Pacer,
    clock: &SimClock,
    frames: u64,
    sequential_planes: Option<usize>,
) -> Vec<dioptra::display::stats::FrameRecord> {
    let opts = DriveOptions {
        frames,
        sequential_planes,
    };
    drive(p, clock, presenter, &opts, |_| {}).unwrap()
}

fn display(clock: &SimClock) -> SimDisplay<'_> {
    SimDisplay {
        clock,
        phase: 3_000_000,
        period: PERIOD,
        jitter: 200_000,
        render_ns: 5_000_000,
        stalls: BTreeMap::new(),
        skipped: BTreeSet::new(),
        last_vblank: None,
        shown_at: Vec::new(),
    }
}

fn nominal_off() -> PacerConfig {
    // The nominal rate is 4 % off: the pacer must learn the real one.
    PacerConfig::new((PERIOD as f64 * 0.96) as u64)
}

#[test]
fn predicts_the_period_and_hits_every_refresh() {
    let clock = SimClock(Cell::new(0));
    let mut d = display(&clock);
    let mut p = Pacer::new(nominal_off());
    let frames = run(&mut d, &mut p, &clock, 600, None);
    assert!(
        (p.period_ns() / PERIOD as f64 - 1.0).abs() < 1e-3,
        "period {}",
        p.period_ns()
    );
    // After two frames to learn the phase and period, no refresh is missed:
    // every frame is shown on the vblank right after the previous one.
    let missed: u32 = frames[3..].iter().map(|f| f.missed).sum();
    assert_eq!(missed, 0);
    for w in d.shown_at[3..].windows(2) {
        assert_eq!(w[1], w[0] + 1);
    }
    // Started as late as allowed: well after the previous vblank.
    // (Probe frames start a period early on purpose.)
    let slack: Vec<f64> = frames[10..]
        .iter()
        .filter(|f| f.index % PROBE_EVERY != PROBE_EVERY - 1)
        .map(|f| (f.target_ns - f.submit_ns) as f64 / 1e6)
        .collect();
    assert!(
        slack
            .iter()
            .all(|&s| (0.0..PERIOD as f64 / 1e6 * 0.5).contains(&s)),
        "{:?}",
        &slack[..5]
    );
}

#[test]
fn injected_stalls_are_counted_exactly() {
    let clock = SimClock(Cell::new(0));
    let mut d = display(&clock);
    // Stalls of 1.5, 2.5 and 0.5 periods miss 2, 3 and 1 refreshes.
    d.stalls = [
        (100, PERIOD * 3 / 2),
        (250, PERIOD * 5 / 2),
        (400, PERIOD / 2),
    ]
    .into_iter()
    .collect();
    let mut p = Pacer::new(nominal_off());
    let frames = run(&mut d, &mut p, &clock, 500, None);
    let missed: BTreeMap<u64, u32> = frames[3..]
        .iter()
        .filter(|f| f.missed > 0)
        .map(|f| (f.index, f.missed))
        .collect();
    assert_eq!(
        missed,
        [(100, 2), (250, 3), (400, 1)]
            .into_iter()
            .collect::<BTreeMap<_, _>>()
    );
    // The interval-based count agrees (Granite: round(interval / period) - 1).
    let dropped: u64 = d.shown_at[3..].windows(2).map(|w| w[1] - w[0] - 1).sum();
    assert_eq!(dropped, 6);
}

#[test]
fn missed_vblanks_are_detected_and_the_phase_restored() {
    let clock = SimClock(Cell::new(0));
    let mut d = display(&clock);
    d.skipped = [50, 51, 300].into_iter().collect();
    let mut p = Pacer::new(nominal_off());
    let frames = run(&mut d, &mut p, &clock, 400, Some(3));
    let total: u32 = frames[3..].iter().map(|f| f.missed).sum();
    assert_eq!(total, 3, "two skipped vblanks in a row, then one");
    // Sequential: the plane of every frame that was on time is the one the
    // lens shows at that refresh (refresh count from the first frame).
    let first = d.shown_at[0];
    let mut on_time = 0;
    for (f, &k) in frames.iter().zip(&d.shown_at).skip(3) {
        if f.missed == 0 {
            assert_eq!(
                f.plane,
                Some(plane_for_refresh(k - first, 3)),
                "frame {}",
                f.index
            );
            on_time += 1;
        }
    }
    assert!(on_time >= 390);
}

#[test]
fn without_feedback_the_nominal_pacer_counts_periods() {
    // A display that shows frames exactly when asked (no feedback): the
    // pacer's period stays the nominal one and nothing counts as missed.
    struct Ideal<'a>(&'a SimClock);
    impl Presenter for Ideal<'_> {
        fn render(&mut self, _: &FramePlan, _: Option<usize>) -> anyhow::Result<f64> {
            self.0 .0.set(self.0 .0.get() + 2_000_000);
            Ok(2.0)
        }
        fn present(&mut self, plan: &FramePlan) -> anyhow::Result<Vec<Shown>> {
            let t = plan.target_ns.max(self.0.now_ns());
            self.0 .0.set(t);
            Ok(vec![Shown {
                index: plan.index,
                at_ns: t,
                observed: true,
            }])
        }
    }
    let clock = SimClock(Cell::new(0));
    let mut p = Pacer::new(PacerConfig::new(PERIOD));
    let frames = run(&mut Ideal(&clock), &mut p, &clock, 100, None);
    assert_eq!(frames.iter().map(|f| f.missed).sum::<u32>(), 0);
    assert!((p.period_ns() - PERIOD as f64).abs() < 2.0);
    let last = frames.last().unwrap();
    assert!(((last.shown_ns - frames[1].shown_ns) as f64 / PERIOD as f64 - 98.0).abs() < 1e-3);
}

/// A compositor like Weston's: vblank k at phase + k * period; a frame
/// handed over at t is composed at the first vblank whose compose time (the
/// previous vblank plus `deadline`) is at or after t, and reported shown at
/// that vblank. FIFO: presenting a frame waits until the previous one was
/// composed (its frame callback). Feedback arrives once a frame is shown.
struct SimCompositor<'a> {
    clock: &'a SimClock,
    phase: u64,
    period: u64,
    deadline: u64,
    render_ns: u64,
    stalls: BTreeMap<u64, u64>,
    /// (frame, vblank) of frames handed over, in order.
    queued: Vec<(u64, u64)>,
    reported: usize,
}

impl Presenter for SimCompositor<'_> {
    fn render(&mut self, plan: &FramePlan, _plane: Option<usize>) -> anyhow::Result<f64> {
        Ok(sim_render(self.clock, self.render_ns, &self.stalls, plan))
    }
    fn present(&mut self, plan: &FramePlan) -> anyhow::Result<Vec<Shown>> {
        let (phase, period, deadline) = (self.phase, self.period, self.deadline);
        Ok(fifo_compose(
            self.clock,
            &mut self.queued,
            &mut self.reported,
            plan.index,
            0,
            |k| phase + k * period,
            deadline,
        ))
    }
}

/// FIFO onto a compositor that composes `deadline` after each vblank
/// (`vblank(k)`): presenting waits for the previous frame's compose; the
/// frame is composed at the first compose after the present and after
/// `ready_ns` (its GPU work's end), and shown at that compose's vblank.
/// Returns the frames whose vblank has passed, reported in order.
fn fifo_compose(
    clock: &SimClock,
    queued: &mut Vec<(u64, u64)>,
    reported: &mut usize,
    index: u64,
    ready_ns: u64,
    vblank: impl Fn(u64) -> u64,
    deadline: u64,
) -> Vec<Shown> {
    let composed = |k: u64| vblank(k - 1) + deadline;
    if let Some(&(_, k)) = queued.last() {
        clock.sleep_until_ns(composed(k));
    }
    let ready = clock.now_ns().max(ready_ns);
    let mut k = queued.last().map_or(1, |&(_, k)| k + 1);
    while composed(k) < ready {
        k += 1;
    }
    queued.push((index, k));
    let now = clock.now_ns();
    let mut shown = Vec::new();
    while *reported < queued.len() {
        let (i, k) = queued[*reported];
        if vblank(k) > now {
            break;
        }
        shown.push(Shown {
            index: i,
            at_ns: vblank(k),
            observed: true,
        });
        *reported += 1;
    }
    shown
}

/// Against a compositor that composes 40 % of a period after each vblank
/// (so a frame must be handed over 60 % of a period before the vblank that
/// shows it, more than the 30 % it takes to render): the pacer brackets that
/// deadline within a few probes, then misses no refresh, starts frames later
/// than FIFO alone would hold them, and counts injected stalls exactly.
#[test]
fn learns_a_compositors_deadline_and_keeps_every_refresh() {
    let clock = SimClock(Cell::new(0));
    let mut c = SimCompositor {
        clock: &clock,
        phase: 2_000_000,
        period: PERIOD,
        deadline: PERIOD * 2 / 5,
        render_ns: PERIOD * 3 / 10,
        stalls: [(400, 2 * PERIOD), (500, 3 * PERIOD)].into_iter().collect(),
        queued: Vec::new(),
        reported: 0,
    };
    let mut p = Pacer::new(nominal_off());
    let frames = run(&mut c, &mut p, &clock, 600, None);
    let (lo, hi) = p.deadline_ns().unwrap();
    let d = (PERIOD * 2 / 5) as f64;
    assert!(lo <= d && d < hi, "bracket {lo}..{hi} around {d}");
    let learning: u32 = frames[..150].iter().map(|f| f.missed).sum();
    assert!(learning <= 6, "{learning} refreshes missed while learning");
    let missed: BTreeMap<u64, (u32, u32)> = frames[150..]
        .iter()
        .filter(|f| f.missed > 0 || f.late_refreshes > 0)
        .map(|f| (f.index, (f.missed, f.late_refreshes)))
        .collect();
    assert_eq!(
        missed,
        [(400, (2, 2)), (500, (3, 3))]
            .into_iter()
            .collect::<BTreeMap<_, _>>()
    );
    // Started as late as the deadline allows: from wake-up to the compose
    // that takes it, less than a render time plus a safety margin (FIFO
    // alone would start it a whole period earlier).
    for f in frames[150..]
        .iter()
        .filter(|f| f.index < 398 || f.index > 510)
    {
        let composed = f.shown_ns - PERIOD + PERIOD * 2 / 5;
        let ahead = composed as f64 - f.wake_ns as f64;
        assert!(
            ahead < 0.3 * PERIOD as f64 + 0.25 * PERIOD as f64,
            "frame {} woke {ahead} ns before its compose",
            f.index
        );
    }
}

/// A compositor like `SimCompositor` in front of a GPU that runs one frame at
/// a time: `render` waits for the frame `in_flight` back to finish on the
/// GPU (its fence), takes 1 ms of CPU and queues the frame's GPU work behind
/// the frame before it. The compositor takes a frame at the first compose
/// after it is handed over *and* its GPU work has ended. GPU time per frame
/// is `share` of the period with a deterministic jitter of ±`jitter`.
struct SimGpuCompositor<'a> {
    clock: &'a SimClock,
    period: u64,
    deadline: u64,
    share: f64,
    jitter: f64,
    in_flight: u64,
    gpu_free: u64,
    /// GPU end of each frame, by index.
    gpu_end: BTreeMap<u64, u64>,
    queued: Vec<(u64, u64)>,
    reported: usize,
}

impl SimGpuCompositor<'_> {
    fn new(clock: &SimClock, share: f64, jitter: f64, in_flight: u64) -> SimGpuCompositor<'_> {
        SimGpuCompositor {
            clock,
            period: PERIOD,
            deadline: PERIOD * 3 / 10,
            share,
            jitter,
            in_flight,
            gpu_free: 0,
            gpu_end: BTreeMap::new(),
            queued: Vec::new(),
            reported: 0,
        }
    }
    fn gpu_ns(&self, index: u64) -> u64 {
        // Uniform in [-1, 1] from a hash of the index.
        let h = index.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11;
        let u = (h as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
        (self.period as f64 * self.share * (1.0 + self.jitter * u)) as u64
    }
}

impl Presenter for SimGpuCompositor<'_> {
    fn render(&mut self, plan: &FramePlan, _plane: Option<usize>) -> anyhow::Result<f64> {
        // The fence of the frame `in_flight` back.
        if let Some(back) = plan.index.checked_sub(self.in_flight) {
            if let Some(&end) = self.gpu_end.get(&back) {
                self.clock.sleep_until_ns(end);
            }
        }
        self.clock.0.set(self.clock.now_ns() + 1_000_000);
        let start = self.clock.now_ns().max(self.gpu_free);
        let gpu = self.gpu_ns(plan.index);
        self.gpu_free = start + gpu;
        self.gpu_end.insert(plan.index, self.gpu_free);
        Ok(gpu as f64 / 1e6)
    }
    fn gpu_done(&mut self, index: u64) -> Option<dioptra::display::driver::GpuDone> {
        let end = *self.gpu_end.get(&index)?;
        (end <= self.clock.now_ns()).then(|| dioptra::display::driver::GpuDone {
            end_ns: end,
            gpu_ms: self.gpu_ns(index) as f64 / 1e6,
        })
    }
    fn present(&mut self, plan: &FramePlan) -> anyhow::Result<Vec<Shown>> {
        let (period, deadline) = (self.period, self.deadline);
        Ok(fifo_compose(
            self.clock,
            &mut self.queued,
            &mut self.reported,
            plan.index,
            self.gpu_end[&plan.index],
            |k| 2_000_000 + k * period,
            deadline,
        ))
    }
}

/// Refreshes that showed a frame again, in frames `from..` of a run of
/// `frames` at GPU `share` ± `jitter`, with `in_flight` frames, paced or not.
fn missed_under_load(share: f64, jitter: f64, in_flight: u64, paced: bool, frames: u64) -> u32 {
    let clock = SimClock(Cell::new(0));
    let mut c = SimGpuCompositor::new(&clock, share, jitter, in_flight);
    let mut p = Pacer::new(PacerConfig::measured(PERIOD));
    let mut lp = dioptra::display::driver::FrameLoop::default();
    lp.unpaced = !paced;
    let mut records = Vec::new();
    while (records.len() as u64) < frames {
        records.extend(lp.step(&mut p, &clock, &mut c, None).unwrap());
    }
    // The first 150 frames learn the period, the deadline and the render time.
    records[150..].iter().map(|r| r.missed).sum()
}

/// The GPU takes 85 % of the period, ±10 %: frames in flight miss no more
/// refreshes than one frame at a time, and the paced loop keeps within
/// 0.5 % of frames of what FIFO alone keeps (the goal); at 50 %
/// and 70 % it misses nothing once it has learnt the deadline.
#[test]
fn under_gpu_load_frames_in_flight_miss_no_more_than_one_at_a_time() {
    let n = 2150;
    for (share, jitter) in [(0.5, 0.15), (0.7, 0.15), (0.85, 0.15)] {
        let one = missed_under_load(share, jitter, 1, true, n);
        let two = missed_under_load(share, jitter, 2, true, n);
        let fifo = missed_under_load(share, jitter, 2, false, n);
        eprintln!(
            "share {share}: missed paced 1 in flight {one}, 2 in flight {two}, unpaced {fifo}"
        );
        assert!(
            two <= one,
            "share {share}: 2 in flight missed {two}, 1 in flight {one}"
        );
        assert!(
            two as f64 <= fifo as f64 + 0.005 * (n - 150) as f64,
            "share {share}: paced missed {two}, unpaced {fifo}"
        );
        if share < 0.8 {
            assert_eq!(two, 0, "share {share}");
        }
    }
}

/// Against `SimCompositor`, frames whose render time is `base` of the period
/// plus up to `spread` more (uniform, by a hash of the index), paced or not:
/// the records after the first 150.
fn run_jittered(base: f64, spread: f64, paced: bool) -> Vec<dioptra::display::stats::FrameRecord> {
    let clock = SimClock(Cell::new(0));
    let stalls = (0..1200u64)
        .map(|i| {
            let h = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11;
            let u = h as f64 / (1u64 << 53) as f64;
            (i, (u * spread * PERIOD as f64) as u64)
        })
        .collect();
    let mut c = SimCompositor {
        clock: &clock,
        phase: 2_000_000,
        period: PERIOD,
        deadline: PERIOD * 2 / 5,
        render_ns: (base * PERIOD as f64) as u64,
        stalls,
        queued: Vec::new(),
        reported: 0,
    };
    let mut p = Pacer::new(PacerConfig::measured(PERIOD));
    let mut lp = dioptra::display::driver::FrameLoop::default();
    lp.unpaced = !paced;
    let mut records = Vec::new();
    while records.len() < 1150 {
        records.extend(lp.step(&mut p, &clock, &mut c, None).unwrap());
    }
    records.split_off(150)
}

/// No paced frame reaches the screen before the refresh it was planned
/// for: what a frame shows (a trial's stimulus, an animation's moment) is
/// decided for that refresh, so one shown a refresh early shortens a
/// stimulus, and no miss count would say so. Render times of 0.6 to 1.3
/// periods: a frame planned for the refresh after the next (it cannot make
/// the next even in a quick time) that renders quicker still is held (the
/// simulated compositor's vblanks are its own, phase + k periods, not the
/// pacer's prediction). Without the hold 12 to 68 frames of 1000 were shown
/// early here. Holding costs no more misses than FIFO alone has (within
/// 0.5 % of frames, as `under_gpu_load_...` asks): planned by the median
/// render time, not the lower quartile, it cost up to 10 % more.
#[test]
fn no_frame_is_shown_before_its_target_refresh() {
    for (base, spread) in [(0.6, 0.3), (0.85, 0.3), (0.9, 0.3), (0.95, 0.2), (1.0, 0.3)] {
        let frames = run_jittered(base, spread, true);
        let early: Vec<(u64, f64)> = frames
            .iter()
            .filter(|f| (f.shown_ns as f64) < f.target_ns as f64 - 0.5 * PERIOD as f64)
            .map(|f| (f.index, (f.target_ns as f64 - f.shown_ns as f64) / 1e6))
            .collect();
        let missed = |r: &[dioptra::display::stats::FrameRecord]| -> u32 {
            r.iter().map(|f| f.missed).sum()
        };
        let fifo = missed(&run_jittered(base, spread, false));
        let held = frames.iter().filter(|f| f.held_ms > 0.0).count();
        eprintln!(
            "render {base}..{} periods: missed paced {}, unpaced {fifo}; {held} held",
            base + spread,
            missed(&frames)
        );
        assert!(
            early.is_empty(),
            "render {base}..{}: {} frames shown early (index, ms before the target): {:?}",
            base + spread,
            early.len(),
            &early[..early.len().min(8)]
        );
        assert!(
            missed(&frames) as f64 <= fifo as f64 + 0.005 * frames.len() as f64,
            "render {base}..{}: paced missed {}, unpaced {fifo}",
            base + spread,
            missed(&frames)
        );
    }
}
