//! The window and its swapchain: presents the renderer's display image with
//! FIFO every refresh, recovering from resizes, minimising and out-of-date
//! swapchains.

use super::clock::Clock;
use super::driver::{GpuDone, Presenter, Shown};
use super::pacer::FramePlan;
use super::presentation_time::{FrameFeedback, PresentationFeedback};
use crate::gpu::device_clock::{monotonic_now_ns, DeviceClock};
use crate::gpu::surface::Surface;
use crate::gpu::swapchain::{Acquired, Swapchain};
use crate::gpu::Device;
use crate::passes::SwapTarget;
use crate::render::renderer::FrameTimes;
use crate::render::renderer::{FrameStart, FrameWork, Onscreen, Renderer};
use anyhow::{Context, Result};
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::monitor::MonitorHandle;
use winit::window::{Fullscreen, Window, WindowId};

/// What the event loop reports to the frame loop.
#[derive(Default)]
pub struct WindowEvents {
    pub window: Option<Arc<Window>>,
    pub size: Option<PhysicalSize<u32>>,
    pub resized: bool,
    pub close: bool,
    pub error: Option<String>,
    pub want: WindowWanted,
    /// Keys pressed since the run loop last took them.
    pub keys: Vec<super::keys::Key>,
    /// Whether Shift is held (for the next key).
    pub shift: bool,
}

#[derive(Default, Clone)]
pub struct WindowWanted {
    pub fullscreen: bool,
    /// Monitor index, else the one whose mode matches `match_size`, else the primary.
    pub monitor: Option<usize>,
    pub match_size: Option<[u32; 2]>,
    pub windowed_size: [u32; 2],
}

/// The chosen monitor's refresh, for the nominal pacer.
pub fn monitor_refresh_hz(m: &MonitorHandle) -> Option<f64> {
    m.refresh_rate_millihertz()
        .map(|mhz| mhz as f64 / 1000.0)
        .filter(|&hz| hz > 0.0)
}

impl WindowEvents {
    fn pick_monitor(&self, el: &ActiveEventLoop) -> Option<MonitorHandle> {
        let monitors: Vec<MonitorHandle> = el.available_monitors().collect();
        if let Some(i) = self.want.monitor {
            return monitors.get(i).cloned();
        }
        if let Some([w, h]) = self.want.match_size {
            if let Some(m) = monitors
                .iter()
                .find(|m| m.size() == PhysicalSize::new(w, h))
            {
                return Some(m.clone());
            }
        }
        el.primary_monitor().or_else(|| monitors.first().cloned())
    }
}

impl ApplicationHandler for WindowEvents {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_some() {
            return;
        }
        let mut attrs = Window::default_attributes().with_title("dioptra");
        if self.want.fullscreen {
            match self.pick_monitor(el) {
                Some(m) => attrs = attrs.with_fullscreen(Some(Fullscreen::Borderless(Some(m)))),
                None if self.want.monitor.is_some() => {
                    self.error = Some(format!(
                        "--monitor {}: no such monitor",
                        self.want.monitor.unwrap()
                    ));
                    return;
                }
                None => attrs = attrs.with_fullscreen(Some(Fullscreen::Borderless(None))),
            }
        } else {
            let [w, h] = self.want.windowed_size;
            attrs = attrs.with_inner_size(PhysicalSize::new(w, h));
        }
        match el.create_window(attrs) {
            Ok(w) => {
                self.size = Some(w.inner_size());
                self.window = Some(Arc::new(w));
            }
            Err(e) => self.error = Some(format!("cannot open a window: {e}")),
        }
    }

    fn window_event(&mut self, _el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => self.close = true,
            WindowEvent::Resized(size) => {
                self.size = Some(size);
                self.resized = true;
            }
            WindowEvent::ModifiersChanged(m) => self.shift = m.state().shift_key(),
            WindowEvent::KeyboardInput { event, .. }
                if event.state == winit::event::ElementState::Pressed && !event.repeat =>
            {
                if let Some(k) = super::keys::Key::from_winit(&event.logical_key, self.shift) {
                    self.keys.push(k);
                }
            }
            _ => {}
        }
    }
}

/// Frame indices for the refresh measurement, apart from the frame loop's.
const MEASURE_BASE: u64 = 1 << 62;

/// Presents the renderer's display image into the window.
pub struct WindowPresenter<'a> {
    pub renderer: Renderer,
    // Owners: swapchain before surface (field order is drop order).
    swapchain: Option<Swapchain>,
    surface: Surface,
    /// The image acquired for the frame being rendered, to present next.
    acquired: Option<u32>,
    /// The next frame, begun and its image acquired at the end of the last
    /// present (where FIFO's wait for a free image belongs, outside the
    /// render time the pacer budgets).
    prepared: Option<FrameStart>,
    /// GPU ms of the latest frame known to have finished.
    last_gpu_ms: f64,
    /// Frames of the loop submitted and not yet asked after: (plan index,
    /// slot, ring frame).
    submitted: VecDeque<(u64, usize, u64)>,
    /// Frames whose slot came round again before they were asked after.
    done: BTreeMap<u64, GpuDone>,
    /// The device's timestamps on CLOCK_MONOTONIC.
    gpu_clock: DeviceClock,
    /// `--gpu-load`, and the frames' own GPU times since it was last retuned.
    gpu_load: Option<super::gpu_load::GpuLoad>,
    natural_ms: Vec<f64>,
    last_presented: Option<u64>,
    pub size: [u32; 2],
    pub recreated: u32,
    clock: &'a dyn Clock,
    start_ns: u64,
    /// Extra render time injected at these frames (ms), for tests of miss counting.
    pub stalls: BTreeMap<u64, f64>,
    /// Frames to hand over this many refreshes late: held until that many
    /// periods, less half of one, after their deadline. (Counted against the
    /// deadline, not added to a render time that varies, so the number of
    /// refreshes missed is what was asked for.)
    pub late_by_refreshes: BTreeMap<u64, u32>,
    /// Onsets (1 the first of the run) to hand over this many refreshes
    /// late, as `late_by_refreshes` (`--inject-stall onset:K:Np`).
    pub late_onsets: BTreeMap<u64, u32>,
    onsets: u64,
    /// The period the pacer estimates, for `late_by_refreshes`.
    pub period_ns: f64,
    /// `--pattern flash:K`: which frames light the patch (the renderer has it).
    pub flash: Option<super::flash::FlashPattern>,
    /// `--control`: what each frame shows.
    pub schedule: Option<super::trials::Schedule>,
    /// The compositor's word on when each frame was shown, where it gives it.
    feedback: Option<PresentationFeedback>,
    device: Arc<Device>,
}

impl<'a> WindowPresenter<'a> {
    pub fn new(
        renderer: Renderer,
        surface: Surface,
        size: [u32; 2],
        clock: &'a dyn Clock,
        feedback: Option<PresentationFeedback>,
    ) -> Result<Self> {
        let device = renderer.device().clone();
        let mut p = WindowPresenter {
            renderer,
            swapchain: None,
            surface,
            acquired: None,
            prepared: None,
            last_gpu_ms: 0.0,
            submitted: VecDeque::new(),
            done: BTreeMap::new(),
            gpu_clock: DeviceClock::new(&device)?,
            gpu_load: None,
            natural_ms: Vec::new(),
            last_presented: None,
            size,
            recreated: 0,
            clock,
            start_ns: clock.now_ns(),
            stalls: BTreeMap::new(),
            late_by_refreshes: BTreeMap::new(),
            late_onsets: BTreeMap::new(),
            onsets: 0,
            period_ns: 0.0,
            flash: None,
            schedule: None,
            feedback,
            device,
        };
        p.recreate()?;
        Ok(p)
    }

    /// A new swapchain for the current size (after resize or out-of-date).
    pub fn recreate(&mut self) -> Result<()> {
        // A prepared frame holds an image of the old swapchain, and its
        // slot's semaphore is signalled: submit it empty to consume that.
        if let Some(frame) = self.prepared.take() {
            let acquired = self.acquired.is_some();
            self.renderer.submit_empty(&frame, acquired)?;
        }
        // Frames in flight still use the old swapchain's images.
        self.renderer.wait_idle()?;
        self.device.wait_idle()?;
        self.acquired = None;
        let new = Swapchain::new(
            &self.device,
            &self.surface,
            self.size,
            self.swapchain.as_ref(),
        )?;
        self.swapchain = Some(new);
        self.recreated += 1;
        Ok(())
    }

    pub fn resized(&mut self, size: [u32; 2]) -> Result<()> {
        self.size = size;
        if size[0] > 0 && size[1] > 0 {
            self.recreate()?;
        }
        Ok(())
    }

    pub fn image_count(&self) -> usize {
        self.swapchain.as_ref().map_or(0, |s| s.images.len())
    }

    /// Whether there is anything to present to (a minimised window has zero size).
    pub fn visible(&self) -> bool {
        self.size[0] > 0 && self.size[1] > 0
    }

    /// What the compositor reported since the last call, on our clock.
    fn poll_shown(&mut self, now: u64) -> Result<Vec<Shown>> {
        let Some(fb) = self.feedback.as_mut() else {
            return Ok(Vec::new());
        };
        let clk = fb.clock_id();
        let frames = fb.poll()?;
        // The compositor's clock to ours, sampled now (both monotonic).
        let offset = clk
            .and_then(super::clock::clock_id_now_ns)
            .map(|theirs| self.clock.now_ns() as i128 - theirs as i128);
        Ok(frames
            .into_iter()
            .map(|f| match (f, offset) {
                (FrameFeedback::Presented { index, at_ns, .. }, Some(off)) => Shown {
                    index,
                    at_ns: (at_ns as i128 + off).max(0) as u64,
                    observed: true,
                },
                (FrameFeedback::Presented { index, .. }, None)
                | (FrameFeedback::Discarded { index }, _) => Shown {
                    index,
                    at_ns: now,
                    observed: false,
                },
            })
            .collect())
    }

    /// Measures the display's refresh period (ns) the way Psychtoolbox does:
    /// shows one rendered image `n` times as fast as FIFO takes it and takes
    /// the period from the times the compositor reports. `None` without
    /// present feedback (X11), or if too few frames were reported.
    pub fn measure_refresh(&mut self, n: u64) -> Result<Option<f64>> {
        if self.feedback.is_none() {
            return Ok(None);
        }
        self.renderer.frame_for(None, Some(0.0))?;
        let mut shown = Vec::new();
        for i in 0..n {
            // The same display image again: only the blit.
            self.prepare()?;
            let frame = self.prepared.take().context("no frame prepared")?;
            self.submit(&frame, None)?;
            let plan = FramePlan {
                index: MEASURE_BASE + i,
                wake_ns: 0,
                target_ns: 0,
                target_refresh: 0,
                deadline_ns: 0,
            };
            let index = self.acquired.take().context("no image acquired")?;
            if let Some(fb) = self.feedback.as_mut() {
                fb.request(plan.index);
            }
            let ok = self
                .swapchain
                .as_ref()
                .context("no swapchain")?
                .present(index)?;
            shown.extend(self.poll_shown(self.clock.now_ns())?);
            if !ok {
                self.recreate()?;
            }
        }
        // The last few are shown within a few periods.
        let until = self.clock.now_ns() + 1_000_000_000;
        while (shown.len() as u64) < n && self.clock.now_ns() < until {
            std::thread::sleep(std::time::Duration::from_millis(2));
            shown.extend(self.poll_shown(self.clock.now_ns())?);
        }
        let times: Vec<f64> = shown
            .iter()
            .filter(|s| s.observed && s.index >= MEASURE_BASE)
            .map(|s| s.at_ns as f64)
            .collect();
        if times.len() < 8 {
            return Ok(None);
        }
        let intervals: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
        Ok(super::pacer::period_from_intervals(&intervals))
    }

    /// One try of the start-up sync test (`startup_sync.rs`): shows the
    /// rendered image again as fast as FIFO takes it until enough valid
    /// intervals are known (`startup_sync::enough`) or `cfg.try_ns` has passed. Returns when each
    /// frame was shown, numbered within the try, and how long the try took.
    /// Without present feedback (X11) a frame counts as shown when the
    /// present after it returns having waited, as FIFO makes it. `stall_at`
    /// (frame, ms) sleeps before that frame's present, for tests.
    pub fn sync_try(
        &mut self,
        try_no: u32,
        cfg: &super::startup_sync::SyncTestConfig,
        stall_at: Option<(u64, f64)>,
    ) -> Result<(Vec<super::startup_sync::Sample>, u64)> {
        use super::startup_sync::{enough, Sample};
        if try_no == 0 {
            self.renderer.frame_for(None, Some(0.0))?;
        }
        // Each try its own range of indices, apart from the frame loop's.
        let base = MEASURE_BASE + ((try_no as u64 + 1) << 32);
        let in_try = |i: u64| i >= base && i < base + (1 << 32);
        let start = self.clock.now_ns();
        let mut samples: Vec<Sample> = Vec::new();
        let mut i = 0u64;
        while self.clock.now_ns() - start < cfg.try_ns && !enough(cfg, &samples) {
            self.prepare()?;
            let frame = self.prepared.take().context("no frame prepared")?;
            self.submit(&frame, None)?;
            if let Some((_, ms)) = stall_at.filter(|s| s.0 == i) {
                std::thread::sleep(std::time::Duration::from_secs_f64(ms / 1e3));
            }
            let image = self.acquired.take().context("no image acquired")?;
            if let Some(fb) = self.feedback.as_mut() {
                fb.request(base + i);
            }
            let before = self.clock.now_ns();
            let ok = self
                .swapchain
                .as_ref()
                .context("no swapchain")?
                .present(image)?;
            let now = self.clock.now_ns();
            if self.feedback.is_some() {
                samples.extend(
                    self.poll_shown(now)?
                        .into_iter()
                        .filter(|s| in_try(s.index))
                        .map(|s| Sample {
                            index: s.index - base,
                            at_ns: s.at_ns,
                            observed: s.observed,
                        }),
                );
            } else if i > 0 {
                samples.push(Sample {
                    index: i - 1,
                    at_ns: now,
                    observed: now - before > 1_000_000,
                });
            }
            if !ok {
                self.recreate()?;
            }
            i += 1;
        }
        Ok((samples, self.clock.now_ns() - start))
    }

    /// `--gpu-load PCT`: a busy pass makes every frame's GPU time about
    /// `pct` % of `period_ns`. The frame's own time is measured first: the
    /// median of 10 offscreen frames (after 2 that compile shaders) plus the
    /// blit of the last frame shown (the sync test's frames are blit only);
    /// the pass spins for the rest. Before the frame loop.
    pub fn set_gpu_load(&mut self, pct: f64, period_ns: f64) -> Result<super::gpu_load::GpuLoad> {
        anyhow::ensure!(
            self.prepared.is_none(),
            "--gpu-load: set before the frame loop"
        );
        self.renderer.set_gpu_load(0.0)?;
        let mut ms = Vec::new();
        for _ in 0..12 {
            ms.push(self.renderer.frame_for(None, Some(0.0))?.frame_ms);
        }
        let load = super::gpu_load::GpuLoad::new(pct, period_ns, &ms[2..], self.last_gpu_ms);
        self.renderer.set_gpu_load(load.spin_ms * 1e6)?;
        self.gpu_load = Some(load);
        Ok(load)
    }

    /// How the device's timestamps are put on the pacer's clock.
    pub fn gpu_clock(&self) -> &DeviceClock {
        &self.gpu_clock
    }

    /// The `--gpu-load` as it stands (retuned from the run's frames).
    pub fn gpu_load(&self) -> Option<super::gpu_load::GpuLoad> {
        self.gpu_load
    }

    /// A frame of the loop finished with times `t`: under `--gpu-load`,
    /// every `RETUNE_EVERY` frames the spin is set again from them.
    fn retune_load(&mut self, t: &FrameTimes) -> Result<()> {
        let Some(load) = self.gpu_load.as_mut() else {
            return Ok(());
        };
        self.natural_ms.push(t.frame_ms - t.load_ms);
        if self.natural_ms.len() >= super::gpu_load::RETUNE_EVERY {
            load.retune(&self.natural_ms);
            self.natural_ms.clear();
            let spin = load.spin_ms;
            self.renderer.set_gpu_load(spin * 1e6)?;
        }
        Ok(())
    }

    /// Records and submits frame `frame` (its passes unless `work` is None)
    /// with the copy into the acquired image, in one submission; no wait.
    fn submit(&mut self, frame: &FrameStart, work: Option<FrameWork>) -> Result<()> {
        let index = self.acquired.context("no image acquired")?;
        let sc = self.swapchain.as_ref().context("no swapchain")?;
        let onscreen = Onscreen {
            target: SwapTarget {
                image: sc.images[index as usize],
                extent: sc.extent,
                format: sc.format,
            },
            rendered: sc.rendered_semaphore(index),
        };
        self.renderer.submit(frame, work, Some(onscreen))
    }

    /// Begins the next frame, waiting for the frame N back (the only CPU
    /// wait), and acquires its image.
    fn prepare(&mut self) -> Result<()> {
        if self.prepared.is_some() {
            return Ok(());
        }
        let frame = self.renderer.begin()?;
        if let Some((ring_frame, t)) = frame.finished {
            self.last_gpu_ms = t.frame_ms;
            if let Some(pos) = self.submitted.iter().position(|s| s.2 == ring_frame) {
                let (index, _, _) = self.submitted.remove(pos).unwrap();
                if let Some(done) = self.gpu_done_of(&t) {
                    self.done.insert(index, done);
                }
                self.retune_load(&t)?;
            }
        }
        self.acquire(&frame)?;
        self.prepared = Some(frame);
        Ok(())
    }

    /// When a frame with GPU times `t` ended, on the pacer's clock.
    fn gpu_done_of(&self, t: &FrameTimes) -> Option<GpuDone> {
        let mono = self.gpu_clock.monotonic_ns(t.end_ticks?);
        // CLOCK_MONOTONIC to the pacer's clock (both monotonic), sampled now.
        let offset = self.clock.now_ns() as i128 - monotonic_now_ns() as i128;
        Some(GpuDone {
            end_ns: (mono as i128 + offset).max(0) as u64,
            gpu_ms: t.frame_ms,
        })
    }

    /// Acquires the next image for `frame`, signalling its slot's semaphore.
    fn acquire(&mut self, frame: &FrameStart) -> Result<()> {
        for _ in 0..8 {
            let sc = self.swapchain.as_mut().context("no swapchain")?;
            match sc.acquire(frame.acquire)? {
                // Suboptimal: usable now; recreated after presenting it.
                Acquired::Image { index, .. } => {
                    self.acquired = Some(index);
                    return Ok(());
                }
                Acquired::OutOfDate => self.recreate()?,
            }
        }
        anyhow::bail!("the swapchain stays out of date")
    }
}

impl Presenter for WindowPresenter<'_> {
    fn render(&mut self, plan: &FramePlan, plane: Option<usize>) -> Result<f64> {
        self.prepare()?;
        let frame = self.prepared.take().context("no frame prepared")?;
        // Animate for the moment the frame is meant to be seen.
        let t = plan.target_ns.saturating_sub(self.start_ns) as f64 / 1e9;
        let work = FrameWork {
            only_plane: plane,
            time_s: Some(t),
            flash_white: self.flash.is_some_and(|f| f.white(plan.index)),
            ..FrameWork::default()
        };
        // Trials: the schedule decides, from the refresh the frame is for.
        let mut work = work;
        if let Some(s) = self.schedule.as_mut() {
            let c = s.frame(plan.index, plan.target_refresh, self.clock.now_ns());
            if s.onset_at(plan.index) {
                self.onsets += 1;
                if let Some(&n) = self.late_onsets.get(&self.onsets) {
                    self.late_by_refreshes.insert(plan.index, n);
                }
            }
            work.blank = c.blank;
            work.scene = c.scene;
            // Into this slot's object buffer as it is recorded (`submit`).
            for (scene, object, change) in &c.changes {
                self.renderer.change_object(*scene, *object, change)?;
            }
        }
        // The copy into the swapchain image is part of the frame's own
        // submission: only vkQueuePresentKHR is left for `present`.
        self.submit(&frame, Some(work))?;
        self.submitted
            .push_back((plan.index, frame.slot, frame.frame));
        // Frames never asked after (a run that ended, a recreated swapchain) are forgotten.
        while self.submitted.len() > 16 {
            self.submitted.pop_front();
        }
        while self.done.len() > 16 {
            self.done.pop_first();
        }
        self.gpu_clock.refresh()?;
        if let Some(ms) = self.stalls.get(&plan.index) {
            std::thread::sleep(std::time::Duration::from_secs_f64(ms / 1e3));
        }
        if let Some(&n) = self.late_by_refreshes.get(&plan.index) {
            let until = plan.deadline_ns as f64 + (n as f64 - 0.5) * self.period_ns;
            self.clock.sleep_until_ns(until as u64);
        }
        Ok(self.last_gpu_ms)
    }

    fn gpu_done(&mut self, index: u64) -> Option<GpuDone> {
        if let Some(d) = self.done.remove(&index) {
            return Some(d);
        }
        let pos = self.submitted.iter().position(|s| s.0 == index)?;
        let (_, slot, ring_frame) = self.submitted[pos];
        // A query the GPU has not reached yet, or that failed, is not known.
        let times = self.renderer.try_frame_times(slot, ring_frame).ok()??;
        self.submitted.remove(pos);
        // Retuning cannot fail once the pass exists (it was made at start).
        let _ = self.retune_load(&times);
        self.gpu_done_of(&times)
    }

    fn poll(&mut self) -> Result<Vec<Shown>> {
        let now = self.clock.now_ns();
        Ok(self
            .poll_shown(now)?
            .into_iter()
            .filter(|s| s.index < MEASURE_BASE)
            .collect())
    }

    fn present(&mut self, plan: &FramePlan) -> Result<Vec<Shown>> {
        let index = self.acquired.take().context("no image acquired")?;
        if let Some(fb) = self.feedback.as_mut() {
            fb.request(plan.index);
        }
        let before = self.clock.now_ns();
        let ok = self.swapchain.as_ref().unwrap().present(index)?;
        let now = self.clock.now_ns();
        let shown = match self.feedback.is_some() {
            true => self
                .poll_shown(now)?
                .into_iter()
                .filter(|s| s.index < MEASURE_BASE)
                .collect(),
            false => {
                // FIFO on Wayland (Mesa): the present waits for the frame
                // callback of the previous one. If it had to wait, its return
                // is when the previous frame was shown; if not, that frame was
                // already shown.
                let waited = now - before > 1_000_000;
                self.last_presented
                    .map(|i| Shown {
                        index: i,
                        at_ns: now,
                        observed: waited,
                    })
                    .into_iter()
                    .collect()
            }
        };
        self.last_presented = Some(plan.index);
        if !ok {
            self.recreate()?;
        }
        if self.visible() {
            self.prepare()?;
        }
        Ok(shown)
    }
}

impl Drop for WindowPresenter<'_> {
    fn drop(&mut self) {
        // Frames in flight use the swapchain's images and semaphores.
        let _ = self.renderer.wait_idle();
    }
}

/// Opens the run's window as `want` says, waiting up to 5 s for it: the
/// event loop, its events so far and the window.
pub fn open(want: WindowWanted) -> anyhow::Result<(EventLoop<()>, WindowEvents, Arc<Window>)> {
    use winit::platform::pump_events::EventLoopExtPumpEvents;
    let mut event_loop = EventLoop::new().map_err(|e| no_display_server(&e.to_string()))?;
    let mut events = WindowEvents {
        want,
        ..Default::default()
    };
    for _ in 0..500 {
        if events.window.is_some() || events.error.is_some() {
            break;
        }
        event_loop.pump_app_events(Some(std::time::Duration::from_millis(10)), &mut events);
    }
    if let Some(e) = events.error.take() {
        anyhow::bail!(e);
    }
    let window = events
        .window
        .clone()
        .ok_or_else(|| anyhow::anyhow!("the window did not appear within 5 s"))?;
    Ok((event_loop, events, window))
}

/// What to do when no compositor answers. winit's message carries the
/// source location of its own code, which says nothing to a user: dropped.
fn no_display_server(winit: &str) -> anyhow::Error {
    let reason = match winit.find("os error at ") {
        Some(i) => {
            let rest = &winit[i + "os error at ".len()..];
            // "FILE.rs:LINE: reason"
            rest.find(".rs:")
                .and_then(|j| rest[j + 4..].find(": ").map(|k| &rest[j + 4 + k + 2..]))
                .unwrap_or(rest)
        }
        None => winit,
    };
    anyhow::anyhow!(
        "no display server to open a window on ({}): start a compositor and set \
         WAYLAND_DISPLAY (without a monitor: `weston --backend=headless-backend.so`), \
         or render offscreen with `dioptra render`",
        reason.trim().trim_end_matches('.')
    )
}
