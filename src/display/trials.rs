//! Trials driven from outside (`dioptra run --control -|SOCKET`): JSON-lines
//! commands in, JSON-lines events out. The commands after `load` are queued
//! and run in order, one per frame or across refreshes; what each frame
//! shows is decided here, from the refresh it is planned for, so a stimulus
//! shown for N refreshes is followed by the blank at its onset's refresh +
//! N. Scenes are loaded and their GPU passes built off the frame loop (the
//! run loop's worker threads): a `show` switches to a scene already built,
//! and a `set` changes one of its objects in place (`scene/adjust.rs`),
//! from the frame it is reached at. No Vulkan here.

use super::keys::Key;
use crate::scene::adjust::{self, Change, ObjectInfo};
use serde::Deserialize;
use serde_json::{json, Value};
use std::collections::{HashMap, HashSet, VecDeque};

/// One command line.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "cmd", rename_all = "snake_case", deny_unknown_fields)]
pub enum Command {
    /// Load a scene or built-in stimulus (`builtin:grating?cpd=4&diopters=2.2`)
    /// and build it for the GPU, off the frame loop, under a name.
    Load {
        stimulus: String,
        scene: String,
    },
    /// Change a loaded stimulus's object in place: its distance (scaled
    /// about the head centre) and its Michelson contrast. `object` may be
    /// left out when the stimulus has one.
    Set {
        stimulus: String,
        #[serde(default)]
        object: Option<usize>,
        #[serde(default)]
        diopters: Option<f64>,
        #[serde(default)]
        contrast: Option<f64>,
    },
    /// Mark a trial's start: events until its end name it.
    TrialStart {
        trial: String,
    },
    TrialEnd {},
    /// Show a loaded stimulus for this many refreshes, then blank.
    Show {
        stimulus: String,
        refreshes: u32,
    },
    /// Blank for this many refreshes.
    Blank {
        refreshes: u32,
    },
    /// Wait (blank) until a key is pressed, or the timeout.
    WaitKey {
        timeout_ms: f64,
    },
    /// End the run once the commands before it are done.
    Quit {},
}

/// Why a line is no command: the field at fault where there is one (None:
/// not JSON, or no such command), and a one-line reason.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandError {
    pub key: Option<String>,
    pub message: String,
}

impl CommandError {
    fn at(key: &str, message: impl Into<String>) -> Self {
        CommandError {
            key: Some(key.to_string()),
            message: format!("{key}: {}", message.into()),
        }
    }
}

/// Every field of every command, each optional (see `parse_command`).
#[derive(Deserialize)]
#[allow(dead_code)] // read only for their types
struct AnyFields {
    cmd: Option<String>,
    stimulus: Option<String>,
    scene: Option<String>,
    trial: Option<String>,
    refreshes: Option<u32>,
    timeout_ms: Option<f64>,
    object: Option<usize>,
    diopters: Option<f64>,
    contrast: Option<f64>,
}

/// A command from its line, or a one-line reason it is not one.
pub fn parse_command(line: &str) -> Result<Command, CommandError> {
    // First as every field a command may have, through serde_path_to_error,
    // so that a value of the wrong type names its key (as calibration files
    // do, `calibration/mod.rs`); the tagged enum below loses the path.
    serde_path_to_error::deserialize::<_, AnyFields>(&mut serde_json::Deserializer::from_str(line))
        .map_err(|e| {
            let path = e.path().to_string();
            CommandError {
                key: (!path.is_empty() && path != ".").then_some(path),
                message: e.inner().to_string(),
            }
        })?;
    let c: Command = serde_json::from_str(line).map_err(|e| {
        let message = e.to_string();
        // serde's "missing field `refreshes`" names the key it wants.
        let key = message
            .strip_prefix("missing field `")
            .and_then(|m| m.split_once('`'))
            .map(|(k, _)| k.to_string());
        CommandError { key, message }
    })?;
    match &c {
        Command::Show { refreshes: 0, .. } | Command::Blank { refreshes: 0 } => {
            Err(CommandError::at("refreshes", "must be at least 1"))
        }
        Command::WaitKey { timeout_ms } if !(timeout_ms.is_finite() && *timeout_ms >= 0.0) => {
            Err(CommandError::at(
                "timeout_ms",
                format!("must be a number ≥ 0, got {timeout_ms}"),
            ))
        }
        Command::Set {
            diopters, contrast, ..
        } => adjust::check_values(*diopters, *contrast)
            .map(|_| c.clone())
            .map_err(|e| CommandError::at(e.key, e.message)),
        _ => Ok(c),
    }
}

/// The event for a line that is no command: the run goes on.
pub fn error_event(line: &str, e: &CommandError) -> Value {
    json!({"event": "error", "line": line, "key": e.key, "message": e.message})
}

/// What one frame shows.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameContent {
    pub blank: bool,
    /// The renderer's scene index (when not blank).
    pub scene: usize,
    /// The stimulus's name, or `blank`.
    pub stimulus: String,
    pub trial: Option<String>,
    /// Objects to change before this frame is drawn: (scene, object, change).
    pub changes: Vec<(usize, usize, Change)>,
}

#[derive(Clone, Debug, PartialEq)]
enum Activity {
    Idle,
    Showing {
        stimulus: String,
        scene: usize,
        until_refresh: u64,
        onset_frame: u64,
    },
    Blanking {
        until_refresh: u64,
    },
    WaitingKey {
        deadline_ns: u64,
    },
}

#[derive(Clone, Debug, PartialEq)]
enum Mark {
    Onset {
        stimulus: String,
        refreshes: u32,
    },
    Offset {
        stimulus: String,
        onset_frame: u64,
    },
    TrialStart,
    TrialEnd(String),
    Set {
        stimulus: String,
        object: usize,
        diopters: Option<f64>,
        contrast: Option<f64>,
    },
}

/// A frame's display as the run loop learns it (times on CLOCK_MONOTONIC).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shown {
    pub frame: u64,
    pub shown_refresh: u64,
    pub target_refresh: u64,
    pub onset_ns: u64,
    pub intended_onset_ns: u64,
    pub missed: u32,
}

#[derive(Default)]
pub struct Schedule {
    queue: VecDeque<Command>,
    /// Stimulus name → scene index, once built.
    ready: HashMap<String, usize>,
    /// Scene index → what a `set` may change of its objects.
    objects: HashMap<usize, Vec<ObjectInfo>>,
    /// Changes reached since the last frame was planned.
    changes: Vec<(usize, usize, Change)>,
    loading: HashSet<String>,
    activity: Option<Activity>,
    trial: Option<String>,
    marks: HashMap<u64, Vec<(Mark, Option<String>)>>,
    content: HashMap<u64, FrameContent>,
    onset_refresh: HashMap<u64, u64>,
    events: Vec<Value>,
    quit: bool,
    /// Live keys since the last frame shown: the trial of the frame shown.
    last_shown_trial: Option<String>,
    /// The scene last shown, rendered (unseen) by blank frames.
    last_scene: usize,
}

impl Schedule {
    pub fn push(&mut self, c: Command) {
        self.queue.push_back(c);
    }

    pub fn loading(&mut self, stimulus: &str) {
        self.loading.insert(stimulus.to_string());
    }

    /// A stimulus built: `scene` is its renderer index, `objects` what a
    /// `set` may change of each of its objects.
    pub fn ready(&mut self, stimulus: &str, scene: usize, objects: Vec<ObjectInfo>) {
        self.loading.remove(stimulus);
        self.ready.insert(stimulus.to_string(), scene);
        self.objects.insert(scene, objects);
    }

    /// A load that failed: shows of it are errors.
    pub fn failed(&mut self, stimulus: &str) {
        self.loading.remove(stimulus);
    }

    /// `quit` reached.
    pub fn quit(&self) -> bool {
        self.quit
    }

    /// Nothing queued or going on.
    pub fn idle(&self) -> bool {
        self.queue.is_empty()
            && matches!(self.activity, None | Some(Activity::Idle))
            && self.loading.is_empty()
    }

    /// Events that became known (errors, timeouts), in order.
    pub fn take_events(&mut self) -> Vec<Value> {
        std::mem::take(&mut self.events)
    }

    fn mark(&mut self, frame: u64, m: Mark) {
        let trial = self.trial.clone();
        self.marks.entry(frame).or_default().push((m, trial));
    }

    /// What frame `frame`, planned for refresh `target_refresh`, shows;
    /// runs the queue up to it. `now_ns` times key waits.
    pub fn frame(&mut self, frame: u64, target_refresh: u64, now_ns: u64) -> FrameContent {
        // Blank frames render the scene to come (or the last), unseen.
        let blank = |s: &Schedule| FrameContent {
            blank: true,
            scene: s.upcoming_scene(),
            stimulus: "blank".into(),
            trial: s.trial.clone(),
            changes: Vec::new(),
        };
        let out = loop {
            match self.activity.clone().unwrap_or(Activity::Idle) {
                Activity::Showing {
                    stimulus,
                    scene,
                    until_refresh,
                    onset_frame,
                } => {
                    if target_refresh < until_refresh {
                        break FrameContent {
                            blank: false,
                            scene,
                            stimulus,
                            trial: self.trial.clone(),
                            changes: Vec::new(),
                        };
                    }
                    self.mark(
                        frame,
                        Mark::Offset {
                            stimulus,
                            onset_frame,
                        },
                    );
                    self.activity = Some(Activity::Idle);
                }
                Activity::Blanking { until_refresh } => {
                    if target_refresh < until_refresh {
                        break blank(self);
                    }
                    self.activity = Some(Activity::Idle);
                }
                Activity::WaitingKey { deadline_ns } => {
                    if now_ns < deadline_ns {
                        break blank(self);
                    }
                    self.events
                        .push(json!({"event": "timeout", "trial": self.trial, "frame": frame}));
                    self.activity = Some(Activity::Idle);
                }
                Activity::Idle => {
                    let Some(c) = self.queue.front().cloned() else {
                        break blank(self);
                    };
                    match c {
                        Command::Show {
                            stimulus,
                            refreshes,
                        } => {
                            if let Some(&scene) = self.ready.get(&stimulus) {
                                self.queue.pop_front();
                                self.mark(
                                    frame,
                                    Mark::Onset {
                                        stimulus: stimulus.clone(),
                                        refreshes,
                                    },
                                );
                                self.activity = Some(Activity::Showing {
                                    stimulus,
                                    scene,
                                    until_refresh: target_refresh + refreshes as u64,
                                    onset_frame: frame,
                                });
                            } else if self.loading.contains(&stimulus) {
                                // Not built yet: blank until it is.
                                break blank(self);
                            } else {
                                self.queue.pop_front();
                                self.events.push(json!({
                                    "event": "error",
                                    "message": format!("show: no stimulus '{stimulus}' loaded"),
                                }));
                            }
                        }
                        Command::Set {
                            stimulus,
                            object,
                            diopters,
                            contrast,
                        } => {
                            if self.loading.contains(&stimulus) {
                                // Not built yet: blank until it is.
                                break blank(self);
                            }
                            self.queue.pop_front();
                            match self.set(&stimulus, object, diopters, contrast) {
                                Ok((scene, object, change)) => {
                                    self.changes.push((scene, object, change));
                                    self.mark(
                                        frame,
                                        Mark::Set {
                                            stimulus,
                                            object,
                                            diopters,
                                            contrast,
                                        },
                                    );
                                }
                                Err(e) => self.events.push(json!({
                                    "event": "error",
                                    "command": "set",
                                    "stimulus": stimulus,
                                    "key": e.key,
                                    "message": e.message,
                                })),
                            }
                        }
                        Command::Blank { refreshes } => {
                            self.queue.pop_front();
                            self.activity = Some(Activity::Blanking {
                                until_refresh: target_refresh + refreshes as u64,
                            });
                        }
                        Command::WaitKey { timeout_ms } => {
                            self.queue.pop_front();
                            self.activity = Some(Activity::WaitingKey {
                                deadline_ns: now_ns + (timeout_ms * 1e6) as u64,
                            });
                        }
                        Command::TrialStart { trial } => {
                            self.queue.pop_front();
                            self.trial = Some(trial);
                            self.mark(frame, Mark::TrialStart);
                        }
                        Command::TrialEnd {} => {
                            self.queue.pop_front();
                            if let Some(t) = self.trial.clone() {
                                self.mark(frame, Mark::TrialEnd(t));
                            }
                            self.trial = None;
                        }
                        Command::Quit {} => {
                            self.queue.pop_front();
                            self.quit = true;
                            break blank(self);
                        }
                        // Loads never reach the queue (the run loop starts them).
                        Command::Load { .. } => {
                            self.queue.pop_front();
                        }
                    }
                }
            }
        };
        let mut out = out;
        out.changes = std::mem::take(&mut self.changes);
        if !out.blank {
            self.last_scene = out.scene;
        }
        self.content.insert(frame, out.clone());
        out
    }

    /// A `set` of a built stimulus: its scene, the object and the change.
    fn set(
        &self,
        stimulus: &str,
        object: Option<usize>,
        diopters: Option<f64>,
        contrast: Option<f64>,
    ) -> Result<(usize, usize, Change), adjust::SetError> {
        let err = |key, message: String| adjust::SetError { key, message };
        let Some(&scene) = self.ready.get(stimulus) else {
            return Err(err(
                "stimulus",
                format!("set: no stimulus '{stimulus}' loaded"),
            ));
        };
        let infos = &self.objects[&scene];
        if infos.is_empty() {
            return Err(err(
                "stimulus",
                format!("set: '{stimulus}' is precomputed layers (a folder): nothing in it can be changed"),
            ));
        }
        let object = match object {
            Some(o) if o < infos.len() => o,
            Some(o) => {
                return Err(err(
                    "object",
                    format!(
                        "'{stimulus}' has {} object{}, no object {o}",
                        infos.len(),
                        if infos.len() == 1 { "" } else { "s" }
                    ),
                ))
            }
            None if infos.len() == 1 => 0,
            None => {
                return Err(err(
                    "object",
                    format!("'{stimulus}' has {} objects: name one", infos.len()),
                ))
            }
        };
        let change = adjust::change(&infos[object], diopters, contrast).map_err(|e| {
            err(
                e.key,
                format!("{}: object {object} of '{stimulus}': {}", e.key, e.message),
            )
        })?;
        Ok((scene, object, change))
    }

    /// The scene of the next `show` if it is built, else the last shown.
    fn upcoming_scene(&self) -> usize {
        self.queue
            .iter()
            .find_map(|c| match c {
                Command::Show { stimulus, .. } => Some(self.ready.get(stimulus).copied()),
                _ => None,
            })
            .flatten()
            .unwrap_or(self.last_scene)
    }

    /// Whether frame `frame` (planned, not yet shown) is a stimulus's onset.
    pub fn onset_at(&self, frame: u64) -> bool {
        self.marks
            .get(&frame)
            .is_some_and(|m| m.iter().any(|(m, _)| matches!(m, Mark::Onset { .. })))
    }

    /// What frame `frame` showed (its stimulus and trial), if planned.
    pub fn content(&self, frame: u64) -> Option<&FrameContent> {
        self.content.get(&frame)
    }

    /// A key pressed: the event names it, its time and the trial of the
    /// frame it arrived at (`at_frame`, for replayed keys) or of the frame
    /// on screen (live keys). A key ends a wait for one.
    pub fn key(&mut self, key: Key, at_frame: Option<u64>, now_ns: u64) -> Value {
        let trial = match at_frame {
            Some(f) => self.content.get(&f).and_then(|c| c.trial.clone()),
            None => self.last_shown_trial.clone(),
        };
        if matches!(self.activity, Some(Activity::WaitingKey { .. })) {
            self.activity = Some(Activity::Idle);
        }
        json!({
            "event": "key",
            "key": key.to_string(),
            "trial": trial,
            "frame": at_frame,
            "time_monotonic_ns": now_ns,
        })
    }

    /// A frame's display time became known: the onset, offset and trial
    /// events it carries, with the compositor's figures.
    pub fn shown(&mut self, s: &Shown) -> Vec<Value> {
        if let Some(c) = self.content.get(&s.frame) {
            self.last_shown_trial = c.trial.clone();
        }
        let mut out = Vec::new();
        for (m, trial) in self.marks.remove(&s.frame).unwrap_or_default() {
            let base = json!({
                "trial": trial,
                "frame": s.frame,
                "refresh": s.shown_refresh,
                "target_refresh": s.target_refresh,
                "onset_monotonic_ns": s.onset_ns,
                "intended_onset_monotonic_ns": s.intended_onset_ns,
                "missed": s.missed,
            });
            let mut v = base;
            match m {
                Mark::Onset {
                    stimulus,
                    refreshes,
                } => {
                    self.onset_refresh.insert(s.frame, s.shown_refresh);
                    // `show N` is N refreshes from the one that first showed
                    // it: an onset that missed its refresh moves the offset
                    // along (as Psychtoolbox schedules from the last flip),
                    // for every frame not yet planned.
                    if let Some(Activity::Showing {
                        until_refresh,
                        onset_frame,
                        ..
                    }) = self.activity.as_mut()
                    {
                        if *onset_frame == s.frame {
                            *until_refresh = s.shown_refresh + refreshes as u64;
                        }
                    }
                    v["event"] = "onset".into();
                    v["stimulus"] = stimulus.into();
                    v["requested_refreshes"] = refreshes.into();
                }
                Mark::Offset {
                    stimulus,
                    onset_frame,
                } => {
                    v["event"] = "offset".into();
                    v["stimulus"] = stimulus.into();
                    v["onset_frame"] = onset_frame.into();
                    // How long it was on, by the display's own refresh counts.
                    v["refreshes"] = self
                        .onset_refresh
                        .remove(&onset_frame)
                        .map(|r| s.shown_refresh.saturating_sub(r))
                        .into();
                }
                Mark::TrialStart => v["event"] = "trial_start".into(),
                Mark::Set {
                    stimulus,
                    object,
                    diopters,
                    contrast,
                } => {
                    v["event"] = "set".into();
                    v["stimulus"] = stimulus.into();
                    v["object"] = object.into();
                    v["diopters"] = diopters.into();
                    v["contrast"] = contrast.into();
                }
                Mark::TrialEnd(t) => {
                    v["event"] = "trial_end".into();
                    v["trial"] = t.into();
                }
            }
            out.push(v);
        }
        self.content.retain(|&f, _| f + 1024 > s.frame);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grating() -> Vec<ObjectInfo> {
        adjust::objects(&crate::scene::load_scene("builtin:grating?diopters=2.5").unwrap())
    }

    fn run(s: &mut Schedule, frames: u64) -> Vec<FrameContent> {
        (0..frames).map(|f| s.frame(f, f, f * 25_000_000)).collect()
    }

    #[test]
    fn commands_parse_and_bad_ones_are_one_line() {
        assert_eq!(
            parse_command(r#"{"cmd":"show","stimulus":"a","refreshes":3}"#).unwrap(),
            Command::Show {
                stimulus: "a".into(),
                refreshes: 3
            }
        );
        for bad in [
            r#"{"cmd":"show","stimulus":"a","refreshes":0}"#,
            r#"{"cmd":"shine"}"#,
            r#"{"cmd":"show","stimulus":"a"}"#,
            r#"{"cmd":"blank","refreshes":2,"extra":1}"#,
            r#"{"cmd":"wait_key","timeout_ms":-1}"#,
            "not json",
        ] {
            let e = parse_command(bad).unwrap_err();
            assert!(!e.message.contains('\n'), "{bad}: {e:?}");
        }
        for (bad, key) in [
            (
                r#"{"cmd":"show","stimulus":"a","refreshes":0}"#,
                Some("refreshes"),
            ),
            (
                r#"{"cmd":"set","stimulus":"a","diopters":0}"#,
                Some("diopters"),
            ),
            (
                r#"{"cmd":"set","stimulus":"a","diopters":-2}"#,
                Some("diopters"),
            ),
            (
                r#"{"cmd":"set","stimulus":"a","contrast":1.2}"#,
                Some("contrast"),
            ),
            (r#"{"cmd":"set","stimulus":"a"}"#, Some("diopters")),
            (r#"{"cmd":"set","stimulus":"a","size":2}"#, None),
            (
                r#"{"cmd":"set","stimulus":"a","diopters":"2"}"#,
                Some("diopters"),
            ),
            (
                r#"{"cmd":"show","stimulus":"a","refreshes":-3}"#,
                Some("refreshes"),
            ),
            (
                r#"{"cmd":"set","stimulus":7,"contrast":0.5}"#,
                Some("stimulus"),
            ),
            (r#"{"cmd":"show","stimulus":"a"}"#, Some("refreshes")),
        ] {
            assert_eq!(parse_command(bad).unwrap_err().key.as_deref(), key, "{bad}");
        }
        assert_eq!(
            parse_command(r#"{"cmd":"set","stimulus":"a","contrast":0.5}"#).unwrap(),
            Command::Set {
                stimulus: "a".into(),
                object: None,
                diopters: None,
                contrast: Some(0.5)
            }
        );
    }

    #[test]
    fn a_stimulus_shows_for_exactly_its_refreshes_then_blank() {
        let mut s = Schedule::default();
        s.ready("g", 1, grating());
        s.push(Command::TrialStart { trial: "t1".into() });
        s.push(Command::Show {
            stimulus: "g".into(),
            refreshes: 3,
        });
        s.push(Command::Blank { refreshes: 2 });
        s.push(Command::TrialEnd {});
        let f = run(&mut s, 8);
        let shown: Vec<bool> = f.iter().map(|c| !c.blank).collect();
        assert_eq!(shown, [true, true, true, false, false, false, false, false]);
        assert_eq!(f[0].scene, 1);
        assert_eq!(f[0].trial.as_deref(), Some("t1"));
        assert_eq!(f[5].trial, None, "the trial ended after the blank");
        // Frame 1 shown a refresh late: the offset is still at refresh 3.
        let mut ev = Vec::new();
        for (frame, refresh) in [(0u64, 0u64), (1, 2), (2, 2), (3, 3)] {
            ev.extend(s.shown(&Shown {
                frame,
                shown_refresh: refresh,
                target_refresh: frame,
                onset_ns: refresh * 25,
                intended_onset_ns: frame * 25,
                missed: 0,
            }));
        }
        let names: Vec<&str> = ev.iter().map(|e| e["event"].as_str().unwrap()).collect();
        assert_eq!(names, ["trial_start", "onset", "offset"]);
        assert_eq!(ev[2]["refreshes"], 3);
        assert_eq!(ev[2]["trial"], "t1");
    }

    /// The onset shown a refresh late, as the frames after it were already
    /// re-planned on the display's phase (targets 1, 2, ... again): the
    /// offset moves with the onset, so the stimulus is on for its 10
    /// refreshes by the display's counts, not 9.
    #[test]
    fn a_late_onset_moves_its_offset() {
        let mut s = Schedule::default();
        s.ready("g", 1, grating());
        s.push(Command::Show {
            stimulus: "g".into(),
            refreshes: 10,
        });
        // Frame 0 is planned for refresh 0 and shown at refresh 1; its
        // display time is known once frame 2 is being planned.
        let mut shown_at = Vec::new();
        let mut ev = Vec::new();
        for f in 0..16u64 {
            let target = if f == 0 { 0 } else { f + 1 };
            let c = s.frame(f, target, f * 25_000_000);
            shown_at.push((target, !c.blank));
            if f >= 2 {
                let (fr, refresh) = (f - 2, shown_at[(f - 2) as usize].0.max(1));
                ev.extend(s.shown(&Shown {
                    frame: fr,
                    shown_refresh: refresh,
                    target_refresh: fr,
                    onset_ns: 0,
                    intended_onset_ns: 0,
                    missed: (fr == 0) as u32,
                }));
            }
        }
        let on: Vec<u64> = shown_at
            .iter()
            .filter(|x| x.1)
            .map(|x| x.0.max(1))
            .collect();
        assert_eq!(
            on,
            (1..=10).collect::<Vec<_>>(),
            "refreshes showing the stimulus"
        );
        let offset = ev.iter().find(|e| e["event"] == "offset").unwrap();
        assert_eq!(offset["refreshes"], 10, "{offset}");
    }

    #[test]
    fn a_show_waits_for_its_load_and_an_unknown_one_is_an_error() {
        let mut s = Schedule::default();
        s.loading("g");
        s.push(Command::Show {
            stimulus: "g".into(),
            refreshes: 1,
        });
        s.push(Command::Show {
            stimulus: "nope".into(),
            refreshes: 1,
        });
        assert!(s.frame(0, 0, 0).blank);
        assert!(s.take_events().is_empty());
        s.ready("g", 2, grating());
        assert_eq!(s.frame(1, 1, 0).scene, 2);
        assert!(s.frame(2, 2, 0).blank);
        let e = s.take_events();
        assert_eq!(e.len(), 1);
        assert_eq!(e[0]["event"], "error");
        assert!(s.idle());
    }

    #[test]
    fn a_key_ends_a_wait_and_names_its_trial() {
        let mut s = Schedule::default();
        s.push(Command::TrialStart { trial: "t7".into() });
        s.push(Command::WaitKey { timeout_ms: 1000.0 });
        s.push(Command::TrialEnd {});
        s.push(Command::WaitKey { timeout_ms: 10.0 });
        s.frame(0, 0, 0);
        s.frame(1, 1, 25_000_000);
        let k = s.key(Key::from_name("Left").unwrap(), Some(1), 30_000_000);
        assert_eq!(k["trial"], "t7");
        assert_eq!(k["key"], "Left");
        // The wait is over: the trial ends, the next wait times out.
        let c = s.frame(2, 2, 50_000_000);
        assert_eq!(c.trial, None);
        s.frame(3, 3, 75_000_000);
        let e = s.take_events();
        assert_eq!(e.len(), 1);
        assert_eq!(e[0]["event"], "timeout");
    }

    #[test]
    fn a_set_changes_its_object_from_the_frame_it_is_reached_at() {
        let mut s = Schedule::default();
        s.ready("g", 1, grating());
        let fronto = adjust::objects(&crate::scene::load_scene("builtin:fronto").unwrap());
        s.ready("f", 2, fronto);
        s.loading("late");
        s.push(Command::Show {
            stimulus: "g".into(),
            refreshes: 2,
        });
        let set = |stimulus: &str, object, diopters, contrast| Command::Set {
            stimulus: stimulus.into(),
            object,
            diopters,
            contrast,
        };
        s.push(set("g", None, Some(2.0), Some(0.5)));
        s.push(Command::Show {
            stimulus: "g".into(),
            refreshes: 2,
        });
        // Each of these is an error event naming its key; the run goes on.
        s.push(set("f", None, Some(2.0), None));
        s.push(set("f", Some(9), Some(2.0), None));
        s.push(set("f", Some(1), None, Some(0.5)));
        s.push(set("nope", None, Some(2.0), None));
        s.push(set("late", None, Some(2.0), None));
        let f = run(&mut s, 5);
        assert!(f[0].changes.is_empty() && f[1].changes.is_empty());
        // Reached when the first show ends: applied before frame 2 is drawn,
        // the first of the second show.
        assert_eq!(f[2].changes.len(), 1);
        let (scene, object, c) = f[2].changes[0];
        assert_eq!((scene, object), (1, 0));
        assert!((c.scale.unwrap() - 1.25).abs() < 1e-6);
        assert!((c.contrast.unwrap().gain - 0.5).abs() < 1e-6);
        assert!(!f[2].blank && f[2].scene == 1);
        let keys: Vec<_> = s
            .take_events()
            .iter()
            .map(|e| (e["event"].clone(), e["key"].clone()))
            .collect();
        assert_eq!(
            keys,
            [
                ("error".into(), "object".into()),
                ("error".into(), "object".into()),
                ("error".into(), "contrast".into()),
                ("error".into(), "stimulus".into()),
            ]
        );
        // The set on a stimulus still loading waits for it, blank.
        assert!(f[4].blank && !s.idle());
        s.ready("late", 3, grating());
        assert_eq!(s.frame(5, 5, 0).changes.len(), 1);
        assert!(s.idle());
        // The set's event comes with the frame it was drawn in.
        let ev = s.shown(&Shown {
            frame: 2,
            shown_refresh: 2,
            target_refresh: 2,
            onset_ns: 50,
            intended_onset_ns: 50,
            missed: 0,
        });
        let names: Vec<&str> = ev.iter().map(|e| e["event"].as_str().unwrap()).collect();
        assert_eq!(names, ["offset", "set", "onset"]);
        assert_eq!(ev[1]["diopters"], 2.0);
        assert_eq!(ev[1]["contrast"], 0.5);
        assert_eq!(ev[1]["refresh"], 2);
    }
}
