//! The web platform: winit's web backend on the page's `<canvas>`, the GPU
//! opened asynchronously (WebGPU where the browser has it, else WebGL2),
//! egui-winit for egui's input, `performance.now()` for the clock, one
//! thread. The page (`crates/app/web/index.html`) fetches nothing itself:
//! [`start`] fetches the model and the dog with a progress bar, then runs
//! the same [`App`] as the desktop.

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;

use anyhow::{Context as _, anyhow};
use wasm_bindgen::JsCast as _;
use wasm_bindgen::prelude::*;
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::platform::web::{EventLoopExtWebSys as _, WindowAttributesExtWebSys as _};
use winit::window::WindowId;

use super::{Window, WindowHandle};
use crate::app::App;

/// The clock the frame timings and the step budget read (`performance.now()`).
pub use web_time::Instant;

/// The connected gamepads (gilrs' web backend, the browser's Gamepad API).
pub use controller::Gamepads;

/// Seconds since 1970 (names saved recordings).
pub fn unix_seconds() -> u64 {
    (js_sys::Date::now() / 1e3) as u64
}

/// The browser downloads each (file name, bytes) (`dir` means nothing to a
/// page); returns the names.
pub fn save_files(_dir: &std::path::Path, files: &[(String, Vec<u8>)]) -> anyhow::Result<Vec<String>> {
    let js = |e: JsValue| anyhow!("downloading: {e:?}");
    let document = document().context("no document")?;
    for (name, bytes) in files {
        let parts = js_sys::Array::of1(&js_sys::Uint8Array::from(bytes.as_slice()));
        let blob = web_sys::Blob::new_with_u8_array_sequence(&parts).map_err(js)?;
        let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(js)?;
        let link: web_sys::HtmlAnchorElement = document.create_element("a").map_err(js)?.unchecked_into();
        link.set_href(&url);
        link.set_download(name);
        link.click();
        web_sys::Url::revoke_object_url(&url).map_err(js)?;
    }
    Ok(files.iter().map(|(name, _)| format!("downloaded {name}")).collect())
}

/// One thread: a page that is not cross-origin isolated has no shared
/// memory for wasm threads.
pub fn network_threads() -> usize {
    1
}

/// The page's elements the app writes to besides the canvas.
const CANVAS_ID: &str = "mann-canvas";
const STATUS_ID: &str = "mann-status";
const PROGRESS_ID: &str = "mann-progress";

/// Says `text` on the page (the loading line; errors stay there, in words).
fn say(text: &str) {
    if let Some(el) = document().and_then(|d| d.get_element_by_id(STATUS_ID)) {
        el.set_text_content(Some(text));
    }
}

fn document() -> Option<web_sys::Document> {
    web_sys::window()?.document()
}

/// Logs `tracing` events to the browser's console (errors as errors).
struct ConsoleWriter {
    level: tracing::Level,
    line: Vec<u8>,
}

impl std::io::Write for ConsoleWriter {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.line.extend_from_slice(bytes);
        Ok(bytes.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for ConsoleWriter {
    fn drop(&mut self) {
        let text = JsValue::from_str(String::from_utf8_lossy(&self.line).trim_end());
        match self.level {
            tracing::Level::ERROR => web_sys::console::error_1(&text),
            tracing::Level::WARN => web_sys::console::warn_1(&text),
            _ => web_sys::console::log_1(&text),
        }
    }
}

struct Console;

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for Console {
    type Writer = ConsoleWriter;
    fn make_writer(&'a self) -> ConsoleWriter {
        ConsoleWriter { level: tracing::Level::INFO, line: Vec::new() }
    }
    fn make_writer_for(&'a self, meta: &tracing::Metadata<'_>) -> ConsoleWriter {
        ConsoleWriter { level: *meta.level(), line: Vec::new() }
    }
}

/// Logging and panics into the console; then [`start`] runs.
pub fn main() {
    console_error_panic_hook::set_once();
    // No timestamps: std's clock panics on the web, and the console has its own.
    tracing_subscriber::fmt()
        .with_writer(Console)
        .with_ansi(false)
        .without_time()
        .with_env_filter(tracing_subscriber::EnvFilter::new("info,wgpu_core=warn,wgpu_hal=warn,naga=warn"))
        .init();
    wasm_bindgen_futures::spawn_local(async {
        if let Err(e) = start().await {
            let text = format!("{e:#}");
            tracing::error!("{text}");
            say(&text);
        }
    });
}

/// The page's query string as the app's command line: `?crowd=16&camera=side`
/// is `--crowd 16 --camera side`; `backend` (webgpu, webgl) is the page's own.
fn args_from_query() -> anyhow::Result<(crate::Args, Option<String>)> {
    use clap::Parser as _;
    let search = web_sys::window().context("no window")?.location().search().unwrap_or_default();
    let mut argv = vec!["mann-demo".to_string()];
    let mut backend = None;
    for pair in search.trim_start_matches('?').split('&').filter(|p| !p.is_empty()) {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        if key == "backend" {
            backend = Some(value.to_string());
            continue;
        }
        argv.push(format!("--{}", key.replace('_', "-")));
        if !value.is_empty() {
            argv.push(value.to_string());
        }
    }
    let args = crate::Args::try_parse_from(&argv).map_err(|e| anyhow!("the page's address: {e}"))?;
    Ok((args, backend))
}

/// Fetches `url` with the progress bar showing `label`'s bytes.
async fn fetch_bytes(url: &str, label: &str) -> anyhow::Result<Vec<u8>> {
    let window = web_sys::window().context("no window")?;
    let js = |e: JsValue| anyhow!("fetching {url}: {}", e.as_string().unwrap_or_else(|| format!("{e:?}")));
    let response: web_sys::Response =
        wasm_bindgen_futures::JsFuture::from(window.fetch_with_str(url)).await.map_err(js)?.dyn_into().map_err(js)?;
    if !response.ok() {
        anyhow::bail!("fetching {url}: HTTP {} {}", response.status(), response.status_text());
    }
    let total: f64 =
        response.headers().get("content-length").ok().flatten().and_then(|v| v.parse().ok()).unwrap_or(0.0);
    let body = response.body().with_context(|| format!("fetching {url}: no body"))?;
    let reader: web_sys::ReadableStreamDefaultReader = body.get_reader().unchecked_into();
    let progress = document()
        .and_then(|d| d.get_element_by_id(PROGRESS_ID))
        .and_then(|e| e.dyn_into::<web_sys::HtmlProgressElement>().ok());
    // A server's length is a hint, not a promise: never reserve beyond a model's limit for it.
    let mut bytes = Vec::with_capacity((total as u64).min(mann_core::io::MAX_MODEL_BYTES) as usize);
    loop {
        let chunk = wasm_bindgen_futures::JsFuture::from(reader.read()).await.map_err(js)?;
        let done = js_sys::Reflect::get(&chunk, &"done".into()).map_err(js)?.as_bool().unwrap_or(true);
        if done {
            break;
        }
        let value = js_sys::Reflect::get(&chunk, &"value".into()).map_err(js)?;
        bytes.extend_from_slice(&js_sys::Uint8Array::new(&value).to_vec());
        if let Some(p) = &progress {
            p.set_max(total.max(bytes.len() as f64));
            p.set_value(bytes.len() as f64);
        }
        say(&format!("loading {label}: {:.1} of {:.1} MB", bytes.len() as f64 / 1e6, total / 1e6));
    }
    Ok(bytes)
}

/// Fetches the built-in model and dog, builds the app and hands it to winit.
async fn start() -> anyhow::Result<()> {
    let (args, backend) = args_from_query()?;
    for (asset, url, label) in [
        (mann_builtin::Asset::Model, "assets/dog.safetensors", "the model"),
        (mann_builtin::Asset::Character, "assets/dog.glb", "the dog"),
    ] {
        let bytes = fetch_bytes(url, label).await?;
        if mann_builtin::provide(asset, bytes).is_err() {
            anyhow::bail!("{label} was already loaded");
        }
    }
    say("starting");
    let app = App::new(args)?;
    let event_loop = EventLoop::new().context("starting the page's event loop")?;
    event_loop.set_control_flow(ControlFlow::Wait);
    let backends = match backend.as_deref() {
        Some("webgl") => wgpu::Backends::GL,
        Some("webgpu") => wgpu::Backends::BROWSER_WEBGPU,
        None | Some("") => wgpu::Backends::BROWSER_WEBGPU | wgpu::Backends::GL,
        Some(other) => anyhow::bail!("the page's address: backend={other} is not webgpu or webgl"),
    };
    let app = Rc::new(RefCell::new(app));
    let shell = Shell { app: app.clone(), window: None, pending: None, opening: Rc::new(RefCell::new(None)), backends };
    expose_status(app.clone());
    listen_for_drops(app)?;
    event_loop.spawn_app(shell);
    Ok(())
}

/// `window.mannStatus()`: the app's status as JSON text ([`App::status`]);
/// `window.mannSummary()`: what the desktop prints after `--exit-after-s`
/// ([`App::summary`]: frames, real-time factor, where the time went);
/// `window.mannBench(steps)`: µs per network step ([`App::bench_network`]).
fn expose_status(app: Rc<RefCell<App>>) {
    let Some(w) = web_sys::window() else { return };
    for (name, report) in [("mannStatus", App::status as fn(&App) -> serde_json::Value), ("mannSummary", App::summary)]
    {
        let app = app.clone();
        let f = Closure::<dyn Fn() -> String>::new(move || match app.try_borrow() {
            Ok(app) => report(&app).to_string(),
            Err(_) => "null".to_string(),
        });
        let _ = js_sys::Reflect::set(&w, &name.into(), f.as_ref());
        // The page keeps them for its lifetime.
        f.forget();
    }
    let bench = Closure::<dyn Fn(u32) -> f64>::new(move |steps| match app.try_borrow() {
        Ok(app) => app.bench_network(steps),
        Err(_) => f64::NAN,
    });
    let _ = js_sys::Reflect::set(&w, &"mannBench".into(), bench.as_ref());
    bench.forget();
}

/// Files dropped on the page: each read whole, then handed to
/// [`App::load_dropped`] (a `.glb` is a character, else a model).
fn listen_for_drops(app: Rc<RefCell<App>>) -> anyhow::Result<()> {
    let page = document().and_then(|d| d.body()).context("the page has no body")?;
    let over = Closure::<dyn Fn(web_sys::DragEvent)>::new(|e: web_sys::DragEvent| e.prevent_default());
    let drop = Closure::<dyn Fn(web_sys::DragEvent)>::new(move |e: web_sys::DragEvent| {
        // Else the browser opens the file in place of the page.
        e.prevent_default();
        let Some(files) = e.data_transfer().and_then(|d| d.files()) else { return };
        for file in (0..files.length()).filter_map(|i| files.get(i)) {
            let app = app.clone();
            wasm_bindgen_futures::spawn_local(async move {
                let name = file.name();
                match wasm_bindgen_futures::JsFuture::from(file.array_buffer()).await {
                    Ok(buffer) => app.borrow_mut().load_dropped(&name, &js_sys::Uint8Array::new(&buffer).to_vec()),
                    Err(e) => tracing::warn!("reading the dropped {name}: {e:?}"),
                }
            });
        }
    });
    let js = |e: JsValue| anyhow!("listening for dropped files: {e:?}");
    page.add_event_listener_with_callback("dragover", over.as_ref().unchecked_ref()).map_err(js)?;
    page.add_event_listener_with_callback("drop", drop.as_ref().unchecked_ref()).map_err(js)?;
    // The page keeps them for its lifetime.
    over.forget();
    drop.forget();
    Ok(())
}

/// The GPU as the async opening left it, until the next event takes it.
type Opening = Rc<RefCell<Option<anyhow::Result<(renderer::Gpu, wgpu::Surface<'static>)>>>>;

/// The event loop's side of the app: the canvas once it exists.
struct Shell {
    app: Rc<RefCell<App>>,
    window: Option<Window>,
    /// The canvas's window while its GPU opens.
    pending: Option<WindowHandle>,
    opening: Opening,
    backends: wgpu::Backends,
}

impl Shell {
    fn open_canvas(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<()> {
        let canvas = document()
            .and_then(|d| d.get_element_by_id(CANVAS_ID))
            .and_then(|e| e.dyn_into::<web_sys::HtmlCanvasElement>().ok())
            .with_context(|| format!("the page has no <canvas id=\"{CANVAS_ID}\">"))?;
        let attributes = winit::window::Window::default_attributes()
            .with_title(crate::app::TITLE)
            .with_canvas(Some(canvas))
            .with_focusable(true)
            .with_prevent_default(true);
        let handle = Arc::new(event_loop.create_window(attributes).context("opening the canvas")?);
        let (window, opening, backends) = (handle.clone(), self.opening.clone(), self.backends);
        wasm_bindgen_futures::spawn_local(async move {
            let result = open_gpu(window.clone(), backends).await;
            *opening.borrow_mut() = Some(result);
            window.request_redraw();
        });
        self.pending = Some(handle);
        Ok(())
    }

    /// Once the GPU is open: the app draws on it, egui reads the canvas.
    fn finish_opening(&mut self) -> anyhow::Result<()> {
        let Some(result) = self.opening.borrow_mut().take() else { return Ok(()) };
        let handle = self.pending.take().context("the GPU opened without a canvas")?;
        let (gpu, surface) = result?;
        let mut app = self.app.borrow_mut();
        let max_texture = app.open_on(handle.clone(), gpu, surface)?;
        self.window = Some(Window::new(handle, app.egui_ctx(), max_texture));
        if let Some(el) = document().and_then(|d| d.get_element_by_id("mann-loading")) {
            let _ = el.set_attribute("hidden", "");
        }
        Ok(())
    }
}

/// WebGPU if the browser has it (and `backends` allow it), else WebGL2.
async fn open_gpu(
    window: WindowHandle,
    backends: wgpu::Backends,
) -> anyhow::Result<(renderer::Gpu, wgpu::Surface<'static>)> {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    let instance = wgpu::util::new_instance_with_webgpu_detection(desc).await;
    let surface = instance
        .create_surface(window)
        .context("this browser offers neither WebGPU nor WebGL2 on the canvas (creating its surface)")?;
    let gpu = renderer::Gpu::request(instance, Some(&surface))
        .await
        .context("this browser offers neither WebGPU nor WebGL2 (no adapter for the canvas)")?;
    Ok((gpu, surface))
}

impl ApplicationHandler for Shell {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_some() || self.pending.is_some() {
            return;
        }
        if let Err(e) = self.open_canvas(event_loop) {
            say(&format!("{e:#}"));
            tracing::error!("{e:#}");
            event_loop.exit();
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        if self.window.is_none() {
            if let WindowEvent::RedrawRequested = event {
                if let Err(e) = self.finish_opening() {
                    say(&format!("{e:#}"));
                    tracing::error!("{e:#}");
                    event_loop.exit();
                    return;
                }
                if let Some(w) = &self.window {
                    w.handle.request_redraw();
                }
            }
            return;
        }
        let Some(w) = &mut self.window else { return };
        let mut app = self.app.borrow_mut();
        match &event {
            WindowEvent::Resized(size) => app.resize(size.width, size.height),
            WindowEvent::RedrawRequested => {
                if let Err(e) = app.frame(w) {
                    say(&format!("{e:#}"));
                    tracing::error!("{e:#}");
                }
                w.handle.request_redraw();
                return;
            }
            WindowEvent::Focused(false) => app.release_keys(),
            _ => {}
        }
        w.on_event(&mut app, &event);
    }
}
