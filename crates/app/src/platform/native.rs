//! The native platform: a winit window and event loop, egui-winit for the
//! egui input, the clipboard and the cursor, gilrs gamepads (in
//! `controller::Gamepads`), std threads and `std::time`.

use std::sync::Arc;

use anyhow::Context as _;
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::WindowId;

use super::Window;
use crate::app::App;

/// The clock the frame timings and the step budget read.
pub use std::time::Instant;

/// The connected gamepads (gilrs; inert without the `gamepad` feature or udev).
pub use controller::Gamepads;

/// The display connection the GPU instance is opened on.
pub type DisplayHandle = winit::event_loop::OwnedDisplayHandle;

/// Seconds since 1970 (names the saved recordings).
pub fn unix_seconds() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

/// Writes each (file name, bytes) into `dir` (made if missing), each whole
/// or not at all; returns the paths written.
pub fn save_files(dir: &std::path::Path, files: &[(String, Vec<u8>)]) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    files
        .iter()
        .map(|(name, bytes)| {
            let path = dir.join(name);
            mann_core::io::write_atomically(&path, bytes)?;
            Ok(path.display().to_string())
        })
        .collect()
}

/// Threads the user's dog's network steps on when it is not in a crowd's batch.
pub fn network_threads() -> usize {
    mann_core::Mann::default_threads()
}

/// Mesa's software rasterisers (lavapipe, llvmpipe) take their number of
/// rasteriser threads from `LP_NUM_THREADS`; measured on the project's
/// 2-core machine, lavapipe without it rasterised on one thread (wall time
/// equal to CPU time) and the app drew 9.5 instead of 14.5 fps. A value the
/// user set stays; a GPU driver ignores it.
pub fn default_software_rasteriser_threads() {
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        let n = std::thread::available_parallelism().map_or(1, |n| n.get());
        // SAFETY: the first thing `main` does, while no other thread exists to read the environment.
        unsafe { std::env::set_var("LP_NUM_THREADS", n.to_string()) };
    }
}

/// Opens the display, runs the event loop until the window closes or the
/// app asks to exit, and returns the first error of a frame.
pub fn run(app: &mut App) -> anyhow::Result<()> {
    let event_loop = EventLoop::new().context("opening the display (is DISPLAY or WAYLAND_DISPLAY set?)")?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut shell = Shell { app, window: None, error: None };
    event_loop.run_app(&mut shell).context("event loop")?;
    match shell.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The event loop's side of the app: the window once it exists.
struct Shell<'a> {
    app: &'a mut App,
    window: Option<Window>,
    error: Option<anyhow::Error>,
}

impl Shell<'_> {
    fn open_window(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<()> {
        let (width, height) = self.app.window_size();
        let attributes = winit::window::Window::default_attributes()
            .with_title(crate::app::TITLE)
            .with_inner_size(winit::dpi::LogicalSize::new(width, height));
        let handle = Arc::new(event_loop.create_window(attributes).context("creating the window")?);
        let max_texture = self.app.open(handle.clone(), event_loop.owned_display_handle())?;
        self.window = Some(Window::new(handle, self.app.egui_ctx(), max_texture));
        Ok(())
    }
}

impl ApplicationHandler for Shell<'_> {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_some() {
            return;
        }
        if let Err(e) = self.open_window(event_loop) {
            self.error = Some(e);
            event_loop.exit();
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(w) = &mut self.window else { return };
        match &event {
            WindowEvent::CloseRequested => {
                event_loop.exit();
                return;
            }
            WindowEvent::Resized(size) => self.app.resize(size.width, size.height),
            WindowEvent::RedrawRequested => {
                match self.app.frame(w) {
                    Ok(false) => {}
                    Ok(true) => event_loop.exit(),
                    Err(e) => {
                        self.error = Some(e);
                        event_loop.exit();
                    }
                }
                return;
            }
            WindowEvent::Focused(false) => self.app.release_keys(),
            WindowEvent::DroppedFile(path) => {
                let name = path.display().to_string();
                match std::fs::read(path) {
                    Ok(bytes) => self.app.load_dropped(&name, &bytes),
                    Err(e) => tracing::warn!("reading the dropped {name}: {e}"),
                }
            }
            _ => {}
        }
        w.on_event(self.app, &event);
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(w) = &self.window {
            w.handle.request_redraw();
        }
    }
}
