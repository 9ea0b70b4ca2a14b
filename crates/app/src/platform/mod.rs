//! The platform seam: everything the app takes from the machine it runs on
//! — the window and its event loop, keys, the clipboard (through
//! `egui-winit`), gamepads, threads, the clock — comes through this module
//! and no other. The rest of the app (simulation, panels, drawing) names
//! only what is re-exported here, so a web front-end can supply its own
//! `web.rs` with the same items.
//!
//! The surface, in [`native`] (winit, gilrs, std) and in `web` (the page's
//! canvas, the browser's clock, one thread), each with the same names, and
//! in `window` what both windows share (egui on them, the keys):
//! - [`run`]: opens the window, runs the event loop and hands the
//!   [`App`](crate::app::App) its events (keys, resizes, redraws);
//! - [`Window`]: the open window's egui input and output (clipboard, cursor);
//!   [`WindowHandle`] and [`DisplayHandle`] for the GPU surface;
//! - [`Gamepads`]: the connected pads (`poll`, `signal`, `camera_stick`);
//! - [`Instant`] and [`unix_seconds`]: the clock;
//! - [`network_threads`] and [`default_software_rasteriser_threads`]: threads.

#[cfg(not(target_family = "wasm"))]
mod native;
#[cfg(target_family = "wasm")]
mod web;
mod window;

#[cfg(not(target_family = "wasm"))]
pub use native::*;
#[cfg(target_family = "wasm")]
pub use web::*;
pub use window::{Window, WindowHandle};
