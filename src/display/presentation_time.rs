//! Present feedback from a Wayland compositor (wp_presentation, the stable
//! presentation-time protocol): when each frame was shown, as the compositor
//! saw it. This machine's Mesa offers neither VK_KHR_present_wait nor
//! VK_GOOGLE_display_timing, but Weston reports every frame this way, which
//! is what `dioptra run` needs to pace frames and count missed refreshes.
//!
//! The window's wl_surface is Mesa's and winit's; this module only adds a
//! feedback request before each vkQueuePresentKHR (it applies to the next
//! commit, which is the present's) on its own event queue of the same
//! connection, and reads that queue without blocking.

use anyhow::{Context, Result};
use raw_window_handle::{HasDisplayHandle, HasWindowHandle, RawDisplayHandle, RawWindowHandle};
use wayland_backend::client::{Backend, ObjectId};
use wayland_client::protocol::{wl_registry, wl_surface::WlSurface};
use wayland_client::{Connection, Dispatch, EventQueue, Proxy, QueueHandle, WEnum};
use wayland_protocols::wp::presentation_time::client::wp_presentation::{self, WpPresentation};
use wayland_protocols::wp::presentation_time::client::wp_presentation_feedback::{
    self, WpPresentationFeedback,
};

/// What the compositor said of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameFeedback {
    /// Shown at `at_ns` (nanoseconds of the compositor's clock, `clock_id`).
    Presented {
        index: u64,
        at_ns: u64,
        /// The output's refresh period as the compositor states it (0: unknown).
        refresh_ns: u32,
        /// The output's refresh counter (0 when the output has none).
        seq: u64,
        flags: u32,
    },
    /// Never shown (replaced or the surface was hidden).
    Discarded { index: u64 },
}

#[derive(Default)]
struct State {
    presentation: Option<WpPresentation>,
    clock_id: Option<u32>,
    frames: Vec<FrameFeedback>,
}

pub struct PresentationFeedback {
    conn: Connection,
    queue: EventQueue<State>,
    state: State,
    presentation: WpPresentation,
    surface: WlSurface,
}

impl PresentationFeedback {
    /// Feedback for `window`'s surface, if it is a Wayland surface and the
    /// compositor offers wp_presentation; `Ok(None)` otherwise (X11).
    ///
    /// The window must outlive the returned value.
    pub fn new(window: &(impl HasDisplayHandle + HasWindowHandle)) -> Result<Option<Self>> {
        let display = match window.display_handle().map(|h| h.as_raw()) {
            Ok(RawDisplayHandle::Wayland(d)) => d.display,
            _ => return Ok(None),
        };
        let surface = match window.window_handle().map(|h| h.as_raw()) {
            Ok(RawWindowHandle::Wayland(w)) => w.surface,
            _ => return Ok(None),
        };
        // Safety: both pointers are the window's, valid while it lives; the
        // guest backend neither disconnects nor destroys them.
        let backend = unsafe { Backend::from_foreign_display(display.as_ptr().cast()) };
        let conn = Connection::from_backend(backend);
        let id = unsafe { ObjectId::from_ptr(WlSurface::interface(), surface.as_ptr().cast()) }
            .context("the window's wl_surface")?;
        let surface = WlSurface::from_id(&conn, id).context("the window's wl_surface")?;
        let mut queue = conn.new_event_queue::<State>();
        let qh = queue.handle();
        conn.display().get_registry(&qh, ());
        let mut state = State::default();
        // One roundtrip for the globals, one for wp_presentation's clock_id.
        queue.roundtrip(&mut state).context("wayland roundtrip")?;
        let Some(presentation) = state.presentation.clone() else {
            return Ok(None);
        };
        queue.roundtrip(&mut state).context("wayland roundtrip")?;
        Ok(Some(PresentationFeedback {
            conn,
            queue,
            state,
            presentation,
            surface,
        }))
    }

    /// The clock the timestamps are on (a `clockid_t`).
    pub fn clock_id(&self) -> Option<u32> {
        self.state.clock_id
    }

    /// Asks for feedback on the next commit: call just before presenting frame `index`.
    pub fn request(&mut self, index: u64) {
        self.presentation
            .feedback(&self.surface, &self.queue.handle(), index);
    }

    /// What has arrived since the last call, without blocking.
    pub fn poll(&mut self) -> Result<Vec<FrameFeedback>> {
        self.conn.flush().map_err(lost)?;
        if let Some(guard) = self.queue.prepare_read() {
            // Read only what is there: libwayland's read waits for every
            // thread that prepared a read to read too, and winit's
            // pump_events thread sits prepared in a poll until the
            // compositor sends something (after a present, soon; while a
            // frame is held before its present, maybe never). Dropping the
            // guard cancels the read.
            if !readable(&guard) {
                drop(guard);
                return self.dispatch();
            }
            match guard.read() {
                Ok(_) => {}
                Err(wayland_backend::client::WaylandError::Io(e))
                    if e.kind() == std::io::ErrorKind::WouldBlock => {}
                Err(e) => return Err(lost(e)),
            }
        }
        self.dispatch()
    }

    /// The events read so far, dispatched to the feedback they answer.
    fn dispatch(&mut self) -> Result<Vec<FrameFeedback>> {
        self.queue
            .dispatch_pending(&mut self.state)
            .map_err(|e| match e {
                wayland_client::DispatchError::Backend(w) => lost(w),
                other => anyhow::anyhow!("wayland dispatch: {other}"),
            })?;
        Ok(std::mem::take(&mut self.state.frames))
    }
}

/// Whether the connection's socket has data to read now.
fn readable(guard: &wayland_backend::client::ReadEventsGuard) -> bool {
    use std::os::fd::AsRawFd;
    let mut fd = libc::pollfd {
        fd: guard.connection_fd().as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd, a zero timeout.
    let n = unsafe { libc::poll(&mut fd, 1, 0) };
    n > 0 && fd.revents & (libc::POLLIN | libc::POLLERR | libc::POLLHUP) != 0
}

impl Dispatch<wl_registry::WlRegistry, ()> for State {
    fn event(
        state: &mut Self,
        registry: &wl_registry::WlRegistry,
        event: wl_registry::Event,
        _: &(),
        _: &Connection,
        qh: &QueueHandle<Self>,
    ) {
        if let wl_registry::Event::Global {
            name, interface, ..
        } = event
        {
            if interface == WpPresentation::interface().name && state.presentation.is_none() {
                state.presentation = Some(registry.bind(name, 1, qh, ()));
            }
        }
    }
}

impl Dispatch<WpPresentation, ()> for State {
    fn event(
        state: &mut Self,
        _: &WpPresentation,
        event: wp_presentation::Event,
        _: &(),
        _: &Connection,
        _: &QueueHandle<Self>,
    ) {
        if let wp_presentation::Event::ClockId { clk_id } = event {
            state.clock_id = Some(clk_id);
        }
    }
}

impl Dispatch<WpPresentationFeedback, u64> for State {
    fn event(
        state: &mut Self,
        _: &WpPresentationFeedback,
        event: wp_presentation_feedback::Event,
        index: &u64,
        _: &Connection,
        _: &QueueHandle<Self>,
    ) {
        match event {
            wp_presentation_feedback::Event::Presented {
                tv_sec_hi,
                tv_sec_lo,
                tv_nsec,
                refresh,
                seq_hi,
                seq_lo,
                flags,
            } => {
                let secs = ((tv_sec_hi as u64) << 32) | tv_sec_lo as u64;
                state.frames.push(FrameFeedback::Presented {
                    index: *index,
                    at_ns: secs * 1_000_000_000 + tv_nsec as u64,
                    refresh_ns: refresh,
                    seq: ((seq_hi as u64) << 32) | seq_lo as u64,
                    flags: match flags {
                        WEnum::Value(k) => k.bits(),
                        WEnum::Unknown(u) => u,
                    },
                });
            }
            wp_presentation_feedback::Event::Discarded => state
                .frames
                .push(FrameFeedback::Discarded { index: *index }),
            _ => {}
        }
    }
}

impl Drop for PresentationFeedback {
    fn drop(&mut self) {
        self.presentation.destroy();
        let _ = self.conn.flush();
    }
}

/// A Wayland error as one line: a broken connection is the compositor gone.
fn lost(e: wayland_client::backend::WaylandError) -> anyhow::Error {
    match &e {
        wayland_client::backend::WaylandError::Io(io)
            if matches!(
                io.kind(),
                std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::ConnectionReset
            ) =>
        {
            anyhow::anyhow!("lost the compositor: its Wayland connection closed ({io})")
        }
        _ => anyhow::anyhow!("wayland: {e}"),
    }
}
