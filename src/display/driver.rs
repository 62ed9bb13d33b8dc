//! The frame loop, generic over the clock and the thing frames are shown on,
//! so tests drive the real pacer against a simulated display.

use super::clock::Clock;
use super::pacer::{FramePlan, Pacer};
use super::sequential::plane_for_refresh;
use super::stats::FrameRecord;
use anyhow::Result;

/// Something that renders a frame and shows it.
pub trait Presenter {
    /// Renders the frame (for `plane` in sequential mode); returns GPU ms.
    fn render(&mut self, plan: &FramePlan, plane: Option<usize>) -> Result<f64>;
    /// Submits it for presentation and returns when it was (or will be) shown.
    fn present(&mut self, plan: &FramePlan) -> Result<u64>;
}

pub struct DriveOptions {
    pub frames: u64,
    /// Sequential mode: this many planes, one per refresh.
    pub sequential_planes: Option<usize>,
}

/// Runs `frames` frames and returns one record each.
pub fn drive(
    pacer: &mut Pacer,
    clock: &dyn Clock,
    presenter: &mut dyn Presenter,
    opts: &DriveOptions,
    mut on_frame: impl FnMut(&FrameRecord),
) -> Result<Vec<FrameRecord>> {
    let mut records = Vec::with_capacity(opts.frames as usize);
    for _ in 0..opts.frames {
        let plan = pacer.plan(clock.now_ns());
        clock.sleep_until_ns(plan.wake_ns);
        let wake = clock.now_ns();
        let plane = opts
            .sequential_planes
            .map(|n| plane_for_refresh(plan.target_refresh, n));
        let gpu_ms = presenter.render(&plan, plane)?;
        let submit = clock.now_ns();
        let shown = presenter.present(&plan)?;
        let outcome = pacer.presented(&plan, submit - wake, shown);
        let rec = FrameRecord {
            index: plan.index,
            wake_ns: wake,
            submit_ns: submit,
            target_ns: plan.target_ns,
            shown_ns: shown,
            missed: outcome.missed,
            cpu_ms: (submit - wake) as f64 / 1e6,
            gpu_ms,
            plane,
        };
        on_frame(&rec);
        records.push(rec);
    }
    Ok(records)
}
