//! The features of an experiment as observers of a run's frames
//! (`src/display/session.rs`): trials over the control channel, photometry
//! levels, the onset log, the lens driver's sync lines and the HUD
//! (interactive alignment's is `align::session::Align`). Each holds its own state; the session tells it of
//! each frame's events in the order they were attached.

use super::clock::{Clock, SystemClock};
use super::control::{Control, Endpoint};
use super::keys::{Key, KeyReplay};
use super::onsets::{OnsetLog, OnsetRow, OnsetSource};
use super::pacer::{Feedback, FramePlan};
use super::sequential::sync_line;
use super::session::{write_output, Flow, Frame, Observer};
use super::stats::FrameRecord;
use super::trials::{Schedule, Shown as TrialShown};
use crate::calibration::Calibration;
use crate::pattern::levels::{LevelRun, LevelStep};
use anyhow::{Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Trials over the control channel (`--control`, src/display/control.rs),
/// started once the sync test has passed; the run ends a few frames after
/// the commands do, for their last events.
pub struct Trials {
    endpoint: Option<Endpoint>,
    replay: Option<KeyReplay>,
    control: Option<Control>,
    /// Frames still to run once the commands have ended.
    ending: Option<u32>,
    tail: u32,
    present_to_light_ns: u64,
    /// What a `load`ed folder of layers must have been made for.
    cal: Calibration,
}

impl Trials {
    pub fn new(
        endpoint: Endpoint,
        replay: Option<KeyReplay>,
        frames_in_flight: u32,
        cal: &Calibration,
    ) -> Self {
        Trials {
            endpoint: Some(endpoint),
            replay,
            control: None,
            ending: None,
            tail: frames_in_flight + 4,
            present_to_light_ns: present_to_light_ns(cal),
            cal: cal.clone(),
        }
    }
}

impl Observer for Trials {
    fn start(&mut self, f: &mut Frame<'_, '_>) -> Result<()> {
        if let Some(e) = self.endpoint.take() {
            f.presenter.schedule = Some(Schedule::default());
            let builder = f.presenter.renderer.scene_builder();
            self.control = Some(Control::start(e, builder, &self.cal, self.replay.take())?);
        }
        Ok(())
    }

    fn before_frame(&mut self, f: &mut Frame<'_, '_>, keys: &mut Vec<Key>) -> Result<Flow> {
        let Some(c) = self.control.as_mut() else {
            return Ok(Flow::Go);
        };
        let presenter = &mut *f.presenter;
        if let Some(s) = presenter.schedule.as_mut() {
            let now = f.clock.monotonic_ns(f.clock.now_ns());
            c.before_frame(s, &mut presenter.renderer, std::mem::take(keys), now)?;
            if self.ending.is_none() && c.finished(s) {
                self.ending = Some(self.tail);
            }
        }
        Ok(match self.ending.as_mut() {
            Some(0) => Flow::Stop,
            Some(n) => {
                *n -= 1;
                Flow::Go
            }
            None => Flow::Go,
        })
    }

    fn handed_over(
        &mut self,
        f: &mut Frame<'_, '_>,
        plan: &FramePlan,
        _plane: Option<usize>,
    ) -> Result<()> {
        if let (Some(c), Some(s)) = (self.control.as_mut(), f.presenter.schedule.as_mut()) {
            c.handed_over(s, plan.index, f.clock.monotonic_ns(f.clock.now_ns()))?;
        }
        Ok(())
    }

    fn shown(&mut self, f: &mut Frame<'_, '_>, rec: &FrameRecord, _: &[FrameRecord]) -> Result<()> {
        if let (Some(c), Some(s)) = (self.control.as_mut(), f.presenter.schedule.as_mut()) {
            let light = self.present_to_light_ns;
            c.shown(
                s,
                &TrialShown {
                    frame: rec.index,
                    shown_refresh: rec.shown_refresh,
                    target_refresh: rec.target_refresh,
                    onset_ns: f.clock.monotonic_ns(rec.shown_ns) + light,
                    intended_onset_ns: f.clock.monotonic_ns(rec.target_ns) + light,
                    missed: rec.missed,
                },
            )?;
        }
        Ok(())
    }
}

/// Photometry (`--levels`, src/pattern/levels.rs): each level's flat
/// pattern held in turn; `--log` gets a row per level when the run ends.
pub struct Levels {
    pub run: LevelRun,
    pub cal: Calibration,
    pub log: Option<PathBuf>,
}

impl Observer for Levels {
    fn before_frame(&mut self, f: &mut Frame<'_, '_>, _: &mut Vec<Key>) -> Result<Flow> {
        match self.run.before_frame(f.index, f.clock.now_ns()) {
            LevelStep::Keep => {}
            LevelStep::Switch(p) => f.presenter.renderer.replace_layers(&p.layers(&self.cal)?)?,
            LevelStep::Done => return Ok(Flow::Stop),
        }
        Ok(Flow::Go)
    }

    fn shown(&mut self, _: &mut Frame<'_, '_>, rec: &FrameRecord, _: &[FrameRecord]) -> Result<()> {
        self.run.frame_shown(rec.index, rec.shown_ns, rec.observed);
        Ok(())
    }

    fn finish(&mut self, ok: bool) -> Result<()> {
        match (&self.log, ok) {
            (Some(path), true) => write_output("--log", path, self.run.log_csv().as_bytes()),
            _ => Ok(()),
        }
    }
}

/// The onset log (`--onsets`): a row per frame as it is shown, created once
/// the run is sure to start (a refused run leaves no log).
pub struct Onsets {
    path: PathBuf,
    log: Option<OnsetLog>,
    scene: String,
    feedback: Feedback,
    present_to_light_ns: u64,
    cal: Calibration,
}

impl Onsets {
    pub fn new(path: PathBuf, scene: &str, feedback: Feedback, cal: &Calibration) -> Self {
        Onsets {
            path,
            log: None,
            scene: scene.to_string(),
            feedback,
            present_to_light_ns: present_to_light_ns(cal),
            cal: cal.clone(),
        }
    }
}

impl Observer for Onsets {
    fn start(&mut self, _: &mut Frame<'_, '_>) -> Result<()> {
        self.log = Some(OnsetLog::create(&self.path)?);
        Ok(())
    }

    fn shown(&mut self, f: &mut Frame<'_, '_>, rec: &FrameRecord, _: &[FrameRecord]) -> Result<()> {
        let Some(log) = self.log.as_mut() else {
            return Ok(());
        };
        let mut row = onset_row(
            rec,
            f.clock,
            &self.scene,
            self.feedback,
            self.present_to_light_ns,
            &self.cal,
        );
        row.flash = f.presenter.flash.map(|p| p.white(rec.index));
        if let Some(c) = f
            .presenter
            .schedule
            .as_ref()
            .and_then(|s| s.content(rec.index))
        {
            row.stimulus = c.stimulus.clone();
            row.trial = c.trial.clone();
        }
        log.write(&row)
    }
}

/// The time-multiplexed display's sync lines (`--sync-out`): a line per
/// frame as it is handed over, naming its plane, for the lens driver.
pub struct SyncOut {
    pub out: Box<dyn Write>,
    pub plane_names: Vec<String>,
}

impl Observer for SyncOut {
    fn handed_over(
        &mut self,
        _: &mut Frame<'_, '_>,
        plan: &FramePlan,
        plane: Option<usize>,
    ) -> Result<()> {
        if let Some(p) = plane {
            writeln!(
                self.out,
                "{}",
                sync_line(plan.index, plan.target_refresh, p, &self.plane_names[p])
            )
            .and_then(|_| self.out.flush())
            .context("--sync-out")?;
        }
        Ok(())
    }
}

/// `--hud`: a status line on stderr, rewritten each frame.
pub struct Hud;

impl Observer for Hud {
    fn shown(
        &mut self,
        f: &mut Frame<'_, '_>,
        rec: &FrameRecord,
        earlier: &[FrameRecord],
    ) -> Result<()> {
        let missed: u64 = earlier.iter().map(|r| r.missed as u64).sum();
        eprint!(
            "\rframe {:>6}  period {:>6.2} ms  cpu {:>6.2} ms  gpu {:>6.2} ms  missed {:>4}   ",
            rec.index,
            f.period_ns / 1e6,
            rec.cpu_ms,
            rec.gpu_ms,
            missed + rec.missed as u64
        );
        Ok(())
    }

    fn finish(&mut self, _: bool) -> Result<()> {
        eprintln!();
        Ok(())
    }
}

fn present_to_light_ns(cal: &Calibration) -> u64 {
    (cal.present_to_light_ms * 1e6).round() as u64
}

/// A frame's row of the onset log, on CLOCK_MONOTONIC, light included.
fn onset_row(
    rec: &FrameRecord,
    clock: &SystemClock,
    stimulus: &str,
    feedback: Feedback,
    present_to_light_ns: u64,
    cal: &Calibration,
) -> OnsetRow {
    let source = match (rec.observed, feedback) {
        (false, _) => OnsetSource::Predicted,
        (true, Feedback::PresentationTime) => OnsetSource::PresentationTime,
        (true, _) => OnsetSource::PresentReturn,
    };
    OnsetRow {
        frame: rec.index,
        stimulus: stimulus.to_string(),
        target_refresh: rec.target_refresh,
        intended_onset_monotonic_ns: clock.monotonic_ns(rec.target_ns) + present_to_light_ns,
        onset_monotonic_ns: clock.monotonic_ns(rec.shown_ns) + present_to_light_ns,
        onset_source: source,
        missed: rec.missed,
        plane: rec.plane.map(|p| cal.planes[p].name.clone()),
        flash: None,
        present_to_light_ns,
        trial: None,
    }
}

/// `--display-out PNG`: the display image of the first frame shown, read
/// back once (a precomputed stimulus or a pattern shows the same image in
/// every frame), written when the run ends well.
pub struct DisplayOut {
    path: PathBuf,
    cal: Calibration,
    png: Option<Vec<u8>>,
}

impl DisplayOut {
    pub fn new(path: &Path, cal: &Calibration) -> Self {
        DisplayOut {
            path: path.to_path_buf(),
            cal: cal.clone(),
            png: None,
        }
    }
}

impl Observer for DisplayOut {
    fn shown(&mut self, f: &mut Frame<'_, '_>, _: &FrameRecord, _: &[FrameRecord]) -> Result<()> {
        if self.png.is_none() {
            let display = f.presenter.renderer.read_display()?;
            self.png = Some(crate::render::headless::display_png(&self.cal, &display)?);
        }
        Ok(())
    }

    fn finish(&mut self, ok: bool) -> Result<()> {
        match (&self.png, ok) {
            (Some(png), true) => write_output("--display-out", &self.path, png),
            _ => Ok(()),
        }
    }
}
