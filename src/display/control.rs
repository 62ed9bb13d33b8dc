//! The control channel of `dioptra run --control -|SOCKET`: JSON-lines
//! commands read on a thread of their own, scenes loaded and built for the
//! GPU on worker threads (off the frame loop), and JSON-lines events
//! written back as they happen. What each frame shows is `trials.rs`'s.

use super::command_lines::{read_lines, Line, MAX_LINE_BYTES};
use super::keys::{Key, KeyReplay};
use super::trials::{error_event, parse_command, Command, Schedule, Shown};
use crate::calibration::Calibration;
use crate::passes::ScenePass;
use crate::render::present_reference::Layers;
use crate::render::renderer::{Renderer, SceneBuilder};
use crate::scene::adjust::{self, ObjectInfo};
use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use std::io::{BufReader, Write};
use std::os::unix::net::UnixListener;
use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

/// Where commands come from, opened before the window.
pub enum Endpoint {
    Stdio,
    Socket {
        listener: UnixListener,
        path: SocketPath,
    },
}

impl Endpoint {
    /// `-` for stdin and stdout, else a Unix socket made at that path.
    pub fn open(spec: &str) -> Result<Endpoint> {
        if spec == "-" {
            return Ok(Endpoint::Stdio);
        }
        let path = PathBuf::from(spec);
        if path.exists() {
            bail!(
                "--control {spec}: something is already there (remove it, or name another socket)"
            );
        }
        let listener = UnixListener::bind(&path)
            .with_context(|| format!("--control {spec}: cannot make a socket there"))?;
        Ok(Endpoint::Socket {
            listener,
            path: SocketPath(path),
        })
    }

    /// Events go to stdout: the run's own summary then goes to stderr.
    pub fn is_stdio(&self) -> bool {
        matches!(self, Endpoint::Stdio)
    }
}

enum Built {
    /// Name, pass, what a `set` may change of its objects, build ms.
    Ready(String, Box<ScenePass>, Vec<ObjectInfo>, f64),
    /// Name, a render-shaped folder's layers (src/render/layers_dir.rs), read ms.
    Layers(String, Box<Layers>, f64),
    Failed(String, String),
}

pub struct Control {
    lines: Receiver<Option<Line>>,
    built_tx: Sender<Built>,
    built: Receiver<Built>,
    builder: SceneBuilder,
    /// What a folder of layers must have been made for.
    cal: Arc<Calibration>,
    out: Box<dyn Write + Send>,
    eof: bool,
    replay: Option<KeyReplay>,
    _socket: Option<SocketPath>,
}

impl Control {
    /// Starts reading commands (a socket waits here for its client).
    pub fn start(
        endpoint: Endpoint,
        builder: SceneBuilder,
        cal: &Calibration,
        replay: Option<KeyReplay>,
    ) -> Result<Control> {
        let (tx, lines) = channel();
        let (out, socket): (Box<dyn Write + Send>, _) = match endpoint {
            Endpoint::Stdio => {
                std::thread::spawn(move || read_lines(std::io::stdin().lock(), tx));
                (Box::new(std::io::stdout()), None)
            }
            Endpoint::Socket { listener, path } => {
                let (stream, _) = listener.accept().context("--control: accepting a client")?;
                let reader = stream.try_clone().context("--control: the socket")?;
                std::thread::spawn(move || read_lines(BufReader::new(reader), tx));
                (Box::new(stream) as Box<dyn Write + Send>, Some(path))
            }
        };
        let (built_tx, built) = channel();
        Ok(Control {
            lines,
            built_tx,
            built,
            builder,
            cal: Arc::new(cal.clone()),
            out,
            eof: false,
            replay,
            _socket: socket,
        })
    }

    pub fn emit(&mut self, v: &Value) -> Result<()> {
        log::debug!("control: event {v}");
        writeln!(self.out, "{v}")
            .and_then(|_| self.out.flush())
            .context("--control: writing an event")
    }

    /// Before a frame: new commands queued (loads started on a worker),
    /// scenes built since handed to the renderer, live keys reported.
    pub fn before_frame(
        &mut self,
        schedule: &mut Schedule,
        renderer: &mut Renderer,
        keys: Vec<Key>,
        now_monotonic_ns: u64,
    ) -> Result<()> {
        while let Ok(line) = self.lines.try_recv() {
            let line = match line {
                None => {
                    self.eof = true;
                    break;
                }
                Some(Line::Text(text)) => text,
                Some(Line::TooLong { head, bytes }) => {
                    self.emit(&json!({
                        "event": "error", "key": null, "line": head, "line_bytes": bytes,
                        "message": format!(
                            "a command line of {bytes} bytes, over the {MAX_LINE_BYTES}-byte limit: skipped"
                        ),
                    }))?;
                    continue;
                }
                Some(Line::NotUtf8 { head, at }) => {
                    self.emit(&json!({
                        "event": "error", "key": null, "line": head,
                        "message": format!("a command line that is not UTF-8 (byte {at}): skipped"),
                    }))?;
                    continue;
                }
            };
            if line.trim().is_empty() {
                continue;
            }
            log::debug!(
                "control: command {}",
                line.chars().take(200).collect::<String>()
            );
            match parse_command(&line) {
                Ok(Command::Load { stimulus, scene }) => {
                    schedule.loading(&stimulus);
                    self.load(stimulus, scene);
                }
                Ok(c) => schedule.push(c),
                Err(e) => self.emit(&error_event(&line, &e))?,
            }
        }
        while let Ok(b) = self.built.try_recv() {
            match b {
                Built::Ready(name, pass, objects, ms) => {
                    let scene = renderer.add_scene(*pass);
                    schedule.ready(&name, scene, objects);
                    self.emit(&json!({"event": "loaded", "stimulus": name, "build_ms": ms}))?;
                }
                Built::Layers(name, layers, ms) => match renderer.add_layers(&layers) {
                    Ok(scene) => {
                        schedule.ready(&name, scene, Vec::new());
                        self.emit(&json!({"event": "loaded", "stimulus": name, "build_ms": ms}))?;
                    }
                    Err(e) => {
                        schedule.failed(&name);
                        let message = crate::calibration::error::one_line(&format!("{e:#}"));
                        self.emit(
                            &json!({"event": "error", "stimulus": name, "message": message}),
                        )?;
                    }
                },
                Built::Failed(name, e) => {
                    schedule.failed(&name);
                    self.emit(&json!({"event": "error", "stimulus": name, "message": e}))?;
                }
            }
        }
        for k in keys {
            let v = schedule.key(k, None, now_monotonic_ns);
            self.emit(&v)?;
        }
        Ok(())
    }

    /// The scene read and built for the GPU on a worker thread.
    fn load(&self, name: String, scene: String) {
        let builder = self.builder.clone();
        let tx = self.built_tx.clone();
        if crate::render::layers_dir::is_layers_dir(&scene) {
            let cal = self.cal.clone();
            std::thread::spawn(move || {
                let start = std::time::Instant::now();
                let r = crate::render::layers_dir::load(std::path::Path::new(&scene), &cal);
                let _ = tx.send(match r {
                    Ok(l) => Built::Layers(name, Box::new(l), start.elapsed().as_secs_f64() * 1e3),
                    Err(e) => Built::Failed(name, e.to_string()),
                });
            });
            return;
        }
        std::thread::spawn(move || {
            let start = std::time::Instant::now();
            let r = crate::scene::load_scene(&scene)
                .and_then(|s| Ok((builder.build(&s)?, adjust::objects(&s))));
            let _ = tx.send(match r {
                Ok((p, o)) => {
                    Built::Ready(name, Box::new(p), o, start.elapsed().as_secs_f64() * 1e3)
                }
                Err(e) => {
                    Built::Failed(name, crate::calibration::error::one_line(&format!("{e:#}")))
                }
            });
        });
    }

    /// After frame `frame` was handed over: the keys replayed at it.
    pub fn handed_over(
        &mut self,
        schedule: &mut Schedule,
        frame: u64,
        now_monotonic_ns: u64,
    ) -> Result<()> {
        let keys = self
            .replay
            .as_mut()
            .map(|r| r.due(frame))
            .unwrap_or_default();
        for k in keys {
            let v = schedule.key(k, Some(frame), now_monotonic_ns);
            self.emit(&v)?;
        }
        for v in schedule.take_events() {
            self.emit(&v)?;
        }
        Ok(())
    }

    /// A frame's display time is known: its events.
    pub fn shown(&mut self, schedule: &mut Schedule, s: &Shown) -> Result<()> {
        for v in schedule.shown(s) {
            self.emit(&v)?;
        }
        Ok(())
    }

    /// `quit` reached, or the commands ended and all of them are done.
    pub fn finished(&self, schedule: &Schedule) -> bool {
        schedule.quit() || (self.eof && schedule.idle())
    }
}

/// The socket's path, removed when the run ends (refused or not).
pub struct SocketPath(PathBuf);

impl Drop for SocketPath {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}
