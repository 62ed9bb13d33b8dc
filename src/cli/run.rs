//! `dioptra run`: drive the display, FIFO every refresh, paced and measured.

use crate::display::clock::{Clock, SystemClock};
use crate::display::driver::FrameLoop;
use crate::display::pacer::{Feedback, Pacer, PacerConfig};
use crate::display::presentation_time::PresentationFeedback;
use crate::display::sequential::sync_line;
use crate::display::stats::RunStats;
use crate::display::window::{monitor_refresh_hz, WindowEvents, WindowPresenter, WindowWanted};
use crate::gpu::context::{ContextOptions, GpuContext};
use crate::gpu::surface::{required_extensions, Surface};
use crate::optics::FilterKind;
use crate::render::renderer::{LayerFormat, Placement, RenderOptions, Renderer};
use anyhow::{bail, Context, Result};
use clap::Args;
use raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;
use winit::event_loop::EventLoop;
use winit::platform::pump_events::EventLoopExtPumpEvents;

#[derive(Args, Debug)]
pub struct RunArgs {
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// `builtin:NAME` or an OBJ file (default: the animated builtin:spin).
    #[arg(long, default_value = "builtin:spin")]
    pub scene: String,
    /// Monitor index (default: the one whose resolution matches the calibration).
    #[arg(long)]
    pub monitor: Option<usize>,
    /// A window instead of borderless fullscreen.
    #[arg(long)]
    pub windowed: bool,
    /// Nominal refresh rate (default: the monitor's, else the calibration's).
    #[arg(long)]
    pub refresh_hz: Option<f64>,
    /// Exit after this many presents.
    #[arg(long)]
    pub frames: Option<u64>,
    /// Write the statistics as JSON here.
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// One live status line in the terminal.
    #[arg(long)]
    pub hud: bool,
    /// Time-multiplexed display: one plane per refresh, both eyes.
    #[arg(long)]
    pub sequential: bool,
    /// Sequential mode: a line per frame naming the plane, to this file or FIFO (`-`: stdout).
    #[arg(long)]
    pub sync_out: Option<PathBuf>,
    /// Inject a render stall: FRAME:MS sleeps that long in rendering;
    /// FRAME:Np holds the frame until it misses N refreshes (N - 1/2 periods
    /// past its deadline). Repeatable, for testing miss counting.
    #[arg(long, value_parser = parse_stall)]
    pub inject_stall: Vec<(u64, Stall)>,
    /// Start every frame at once and let FIFO alone hold it back: measures
    /// the display's own cadence.
    #[arg(long)]
    pub unpaced: bool,
    /// Resize the window on each of the first N frames (windowed), for robustness tests.
    #[arg(long, default_value_t = 0)]
    pub resize_storm: u32,
    #[arg(long)]
    pub device: Option<String>,
    /// Frames the CPU may record ahead of the GPU (each with its own command
    /// buffer, object buffer and fence).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub frames_in_flight: u32,
    /// The present pass's form: fragment (default) or compute (same codes).
    #[arg(long, value_enum, default_value = "fragment")]
    pub present: crate::passes::PresentForm,
    /// Run on a surface that shows fewer bits per channel than the monitor has.
    #[arg(long)]
    pub allow_lower_depth: bool,
    /// Show a calibration pattern instead of the scene (see `dioptra render --pattern`).
    #[arg(long, conflicts_with = "scene")]
    pub pattern: Option<String>,
    /// With `--pattern flat:CODE`: step through these codes, FIRST:LAST:STEP
    /// (photometry; the run ends after the last one's hold).
    #[arg(long, requires = "pattern")]
    pub levels: Option<String>,
    /// How long each of `--levels` is held (ms).
    #[arg(long, default_value_t = 1000, requires = "levels")]
    pub hold_ms: u64,
    /// With `--levels`: a CSV row per level, with when it was first shown.
    #[arg(long, requires = "levels")]
    pub log: Option<PathBuf>,
    /// Interactive alignment of `--calibration FILE` over a pattern (default
    /// grid): keys pick a tile and nudge it, `s` saves, `q` quits
    /// (src/align/nudge.rs).
    #[arg(long, requires = "calibration", conflicts_with_all = ["levels", "sequential"])]
    pub align: bool,
    /// Replay key presses from FILE (`<frame> <key>` lines; src/display/keys.rs).
    #[arg(long, requires = "align")]
    pub keys: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stall {
    Ms(f64),
    Refreshes(u32),
}

fn parse_stall(s: &str) -> Result<(u64, Stall), String> {
    let (f, v) = s.split_once(':').ok_or("expected FRAME:MS or FRAME:Np")?;
    let f = f.parse().map_err(|_| format!("bad frame '{f}'"))?;
    if let Some(n) = v.strip_suffix('p') {
        let n: u32 = n
            .parse()
            .map_err(|_| format!("bad refresh count '{v}' (a whole number, then p)"))?;
        return Ok((f, Stall::Refreshes(n)));
    }
    let ms: f64 = v.parse().map_err(|_| format!("bad milliseconds '{v}'"))?;
    if !(ms.is_finite() && ms >= 0.0) {
        return Err(format!("bad milliseconds '{v}'"));
    }
    Ok((f, Stall::Ms(ms)))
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

pub fn run(a: &RunArgs) -> Result<()> {
    if a.frames == Some(0) {
        bail!("--frames 0: must be at least 1");
    }
    // Every output is checked (or opened) before the window and the first frame.
    if let Some(p) = &a.stats {
        crate::render::output::check_file_writable(p).context("--stats")?;
    }
    if let Some(p) = &a.log {
        crate::render::output::check_file_writable(p).context("--log")?;
    }
    let mut sync: Option<Box<dyn Write>> = match &a.sync_out {
        None => None,
        Some(p) if p.as_os_str() == "-" => Some(Box::new(std::io::stdout())),
        Some(p) => Some(Box::new(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .with_context(|| format!("--sync-out: {}: cannot open", p.display()))?,
        )),
    };
    let cal = super::load_calibration(a.calibration.as_ref())?;
    let scene = crate::scene::load_scene(&a.scene)?;
    // --align (src/align/session.rs): the file and the keys checked first.
    let mut aligning = match (a.align, &a.calibration) {
        (true, Some(path)) => Some(crate::align::session::AlignSession::open(
            path,
            &cal,
            a.keys.as_deref(),
        )?),
        _ => None,
    };
    let pattern_spec = a
        .pattern
        .clone()
        .or_else(|| a.align.then(|| "grid".to_string()));
    let pattern = match &pattern_spec {
        Some(p) => {
            let p: crate::pattern::Pattern = p.parse()?;
            p.check(&cal)?;
            Some(p)
        }
        None => None,
    };
    // Photometry: the flat pattern at each level in turn (src/pattern/levels.rs).
    let mut levels = match (&a.levels, &pattern) {
        (Some(l), Some(p)) => {
            let l: crate::pattern::levels::Levels = l.parse().map_err(anyhow::Error::msg)?;
            Some(
                crate::pattern::levels::LevelRun::new(&l, p, &cal, a.hold_ms)
                    .map_err(anyhow::Error::msg)?,
            )
        }
        _ => None,
    };
    let pattern = levels.as_ref().map(|l| l.first().clone()).or(pattern);
    if let Some(hz) = a.refresh_hz {
        if !(hz.is_finite() && hz > 0.0) {
            bail!("--refresh-hz: must be > 0, got {hz}");
        }
    }
    let mut event_loop = EventLoop::new().map_err(|e| no_display_server(&e.to_string()))?;
    let mut events = WindowEvents {
        want: WindowWanted {
            fullscreen: !a.windowed,
            monitor: a.monitor,
            match_size: Some([cal.monitor.width_px, cal.monitor.height_px]),
            windowed_size: [
                cal.monitor.width_px.min(1280),
                cal.monitor.height_px.min(800),
            ],
        },
        ..Default::default()
    };
    let mut tries = 0;
    while events.window.is_none() && events.error.is_none() {
        event_loop.pump_app_events(Some(Duration::from_millis(10)), &mut events);
        tries += 1;
        if tries > 500 {
            bail!("the window did not appear within 5 s");
        }
    }
    if let Some(e) = events.error.take() {
        bail!(e);
    }
    let window = events.window.clone().unwrap();
    let display_handle = window
        .display_handle()
        .context("no display handle")?
        .as_raw();
    let window_handle = window.window_handle().context("no window handle")?.as_raw();
    let ctx = GpuContext::for_surface(
        &ContextOptions::from_env(a.device.clone()),
        required_extensions(display_handle)?,
    )?;
    let nominal_hz = a
        .refresh_hz
        .or_else(|| {
            window
                .current_monitor()
                .as_ref()
                .and_then(monitor_refresh_hz)
        })
        .unwrap_or(cal.monitor.refresh_hz);
    let clock = SystemClock::new();
    let records = {
        let mut surface = Surface::new(ctx.instance(), display_handle, window_handle)?;
        // Before any frame: a surface shallower than the monitor is refused
        // unless allowed, in one line.
        let bits = cal.monitor.bits_per_channel;
        let shown = crate::gpu::surface_format::choose(
            &surface.formats(&ctx.device)?,
            bits,
            a.allow_lower_depth,
        )?;
        // A shallower surface (allowed): encode and dither to its depth.
        let cal = if shown.bits < bits {
            eprintln!(
                "warning: the surface shows {} bits per channel, the monitor {bits}: encoded and dithered to {} bits",
                shown.bits, shown.bits
            );
            cal.at_output_depth(shown.bits)
        } else {
            cal.clone()
        };
        surface.bits = cal.monitor.bits_per_channel;
        let options = RenderOptions {
            filter: Some(FilterKind::Tent),
            placement: Placement::Fused,
            layer_format: LayerFormat::F16,
            with_copy: false,
            views_per_pass: None,
            present: a.present,
            frames_in_flight: a.frames_in_flight as usize,
        };
        let renderer = match &pattern {
            // Drawn through the calibration as shown (its depth included).
            Some(p) => {
                let options = RenderOptions {
                    layer_format: LayerFormat::F32,
                    ..options
                };
                Renderer::for_layers(&ctx.device, &cal, &p.layers(&cal)?, options)?
            }
            None => Renderer::new(&ctx.device, &cal, &scene, options)?,
        };
        let size = events.size.map(|s| [s.width, s.height]).unwrap_or([1, 1]);
        let feedback = PresentationFeedback::new(window.as_ref())?;
        let feedback_kind = if feedback.is_some() {
            Feedback::PresentationTime
        } else {
            Feedback::Cadence
        };
        let mut presenter = WindowPresenter::new(renderer, surface, size, &clock, feedback)?;
        for &(f, stall) in &a.inject_stall {
            match stall {
                Stall::Ms(ms) => presenter.stalls.insert(f, ms).map(|_| ()),
                Stall::Refreshes(n) => presenter.late_by_refreshes.insert(f, n).map(|_| ()),
            };
        }
        // Measure the display's period first (a scene slower than a refresh
        // would only ever show multiples of it).
        let measured = presenter.measure_refresh(24)?;
        let mut pacer = Pacer::new(match measured {
            Some(p) => PacerConfig::measured(p as u64),
            None => PacerConfig::new((1e9 / nominal_hz) as u64),
        });
        let planes = a.sequential.then_some(cal.planes.len());
        let mut records = Vec::new();
        let mut frame_loop = FrameLoop::default();
        frame_loop.unpaced = a.unpaced;
        // A failure mid-run ends the run with one line, after the statistics
        // of the frames so far: the compositor gone (a broken Wayland
        // connection, tested under Weston), and VK_ERROR_DEVICE_LOST or
        // VK_ERROR_SURFACE_LOST_KHR from any submit, acquire, present or
        // fence wait of a frame, which all return errors that reach here
        // (lavapipe cannot be made to lose its device or surface on demand).
        let outcome = (|| -> Result<()> {
            while a.frames.is_none_or(|n| (records.len() as u64) < n) {
                event_loop.pump_app_events(Some(Duration::ZERO), &mut events);
                if events.close {
                    break;
                }
                if let Some(e) = events.error.take() {
                    bail!(e);
                }
                let frame = records.len() as u64 + frame_loop.pending() as u64;
                if let Some(session) = aligning.as_mut() {
                    let r = session.keys(events.keys.drain(..).collect(), frame, &cal)?;
                    if let Some(c) = &r.tiles {
                        presenter.renderer.set_tiles(c);
                    }
                    if r.quit {
                        break;
                    }
                }
                if let Some(l) = levels.as_mut() {
                    use crate::pattern::levels::LevelStep;
                    match l.before_frame(frame, clock.now_ns()) {
                        LevelStep::Keep => {}
                        LevelStep::Switch(p) => {
                            presenter.renderer.replace_layers(&p.layers(&cal)?)?
                        }
                        LevelStep::Done => break,
                    }
                }
                presenter.period_ns = pacer.period_ns();
                if (frame as u32) < a.resize_storm {
                    let k = frame as u32;
                    let want =
                        winit::dpi::PhysicalSize::new(320 + 37 * (k % 17), 200 + 23 * (k % 11));
                    // Wayland applies a client's own resize at once and may send no event.
                    if let Some(size) = window.request_inner_size(want) {
                        events.size = Some(size);
                        events.resized = true;
                    }
                }
                if events.resized {
                    events.resized = false;
                    let s = events.size.unwrap_or_default();
                    presenter.resized([s.width, s.height])?;
                }
                if !presenter.visible() {
                    // Minimised: nothing to present to; wait for the window to come back.
                    std::thread::sleep(Duration::from_millis(10));
                    continue;
                }
                let done = frame_loop.step(&mut pacer, &clock, &mut presenter, planes)?;
                // The lens driver hears of a frame as it is handed over, not
                // once it has been shown.
                if let (Some(out), Some((plan, Some(p)))) = (sync.as_mut(), frame_loop.handed_over)
                {
                    writeln!(
                        out,
                        "{}",
                        sync_line(plan.index, plan.target_refresh, p, &cal.planes[p].name)
                    )
                    .and_then(|_| out.flush())
                    .context("--sync-out")?;
                }
                for rec in done {
                    if a.frames.is_some_and(|n| records.len() as u64 >= n) {
                        break;
                    }
                    if a.hud {
                        let missed: u64 = records
                            .iter()
                            .map(|r: &crate::display::stats::FrameRecord| r.missed as u64)
                            .sum();
                        eprint!(
                            "\rframe {:>6}  period {:>6.2} ms  cpu {:>6.2} ms  gpu {:>6.2} ms  missed {:>4}   ",
                            rec.index,
                            pacer.period_ns() / 1e6,
                            rec.cpu_ms,
                            rec.gpu_ms,
                            missed + rec.missed as u64
                        );
                    }
                    if let Some(l) = levels.as_mut() {
                        l.frame_shown(rec.index, rec.shown_ns, rec.observed);
                    }
                    records.push(rec);
                }
            }
            Ok(())
        })();
        if let (Some(path), Some(l), true) = (&a.log, &levels, outcome.is_ok()) {
            let tmp = path.with_extension("partial");
            std::fs::write(&tmp, l.log_csv())
                .with_context(|| format!("--log: {}: cannot write", tmp.display()))?;
            std::fs::rename(&tmp, path)
                .with_context(|| format!("--log: {}: cannot write", path.display()))?;
        }

        if a.hud {
            eprintln!();
        }
        let stats = RunStats::new(&records, pacer.period_ns(), feedback_kind, a.sequential);
        if outcome.is_ok() {
            println!(
                "{}; swapchain (re)created {} times",
                stats.one_line(),
                presenter.recreated
            );
        }
        if let Some(path) = &a.stats {
            let mut json = serde_json::to_value(&stats)?;
            // Incomplete: the run ended early on an error, named here.
            json["complete"] = outcome.is_ok().into();
            if let Err(e) = &outcome {
                json["error"] = format!("{e:#}").into();
            }
            json["device"] = ctx.device.info().name.clone().into();
            json["nominal_refresh_hz"] = nominal_hz.into();
            json["measured_refresh_ms"] = measured.map(|p| p / 1e6).into();
            json["swapchains"] = presenter.recreated.into();
            json["swapchain_images"] = presenter.image_count().into();
            json["per_frame"] = serde_json::to_value(&records)?;
            let tmp = path.with_extension("json.partial");
            std::fs::write(&tmp, serde_json::to_vec_pretty(&json)?)
                .with_context(|| format!("{}: cannot write", tmp.display()))?;
            std::fs::rename(&tmp, path)
                .with_context(|| format!("{}: cannot write", path.display()))?;
        }
        outcome?;
        records
    };
    let _ = clock.now_ns();
    drop(records);
    ctx.check_validation()
}
