//! `mann-demo`: steer the MANN dog with keys or a gamepad, switch actions,
//! and watch the experts' gating weights live.
//!
//! Loop: the platform's events (`platform`: winit, gamepads, the clock) →
//! egui input / camera / keyboard → fixed 60 Hz simulation steps (`sim`) →
//! scene (`renderer`) + egui panels (`panels`) drawn into the window
//! surface (`gfx`), frame by frame in `app`. See `docs/app.md`.

mod app;
mod camera_rig;
mod gfx;
mod panels;
mod pick;
mod platform;
mod record;
mod sim;

use std::path::PathBuf;

use clap::Parser;

/// Steer the MANN dog, switch actions and watch the experts.
#[derive(Parser, Debug, Clone)]
#[command(name = "mann-demo", version)]
pub struct Args {
    /// Model: a project `.safetensors` file or an original AI4Animation parameter folder
    /// [default: $MANN_MODEL, else the built-in dog model].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The glTF character to draw (its joints are matched to the network's by name)
    /// [default: $MANN_CHARACTER, else the built-in dog].
    #[arg(long)]
    pub character: Option<PathBuf>,
    /// Drive the dog with a control script (JSON, as written by Record) instead of the keyboard.
    #[arg(long)]
    pub script: Option<PathBuf>,
    /// Write the window (scene and panels) to this PNG, then exit; needs --exit-after-s.
    #[arg(long, requires = "exit_after_s")]
    pub screenshot: Option<PathBuf>,
    /// Exit after this many simulated seconds (taking the screenshot first, if asked).
    #[arg(long)]
    pub exit_after_s: Option<f32>,
    /// Render settings: auto (cheap ones on a software rasteriser such as
    /// lavapipe, full ones on a GPU), low or high. The View panel changes them live.
    #[arg(long, default_value = "auto")]
    pub quality: renderer::Quality,
    /// Redraw the panels at most this many times a second, copying them into
    /// the frames between (0: every frame) [default: 10 on a software
    /// rasteriser, 0 on a GPU]. The View panel changes it live.
    #[arg(long, value_parser = parse_panel_hz)]
    pub panel_hz: Option<f32>,
    /// The most dog triangles a frame draws: auto, off or a number. Nearest
    /// first, each dog gets the finest level of detail that fits; auto is
    /// SOFTWARE_TRIANGLE_BUDGET on a software rasteriser (whose vertex stage
    /// runs on one thread) and off on a GPU.
    #[arg(long, default_value = "auto", value_parser = parse_triangle_budget)]
    pub triangle_budget: gfx::TriangleBudget,
    /// The crowd's animation budget, network and apply time a 60 Hz frame
    /// (ms): auto (5) or a number.
    #[arg(long, default_value = "auto", value_parser = parse_crowd_budget)]
    pub crowd_budget_ms: gfx::CrowdBudget,
    /// Storage precision of the network's expert weights: f32, or f16 (half
    /// the bytes to stream per step; the arithmetic stays f32).
    #[arg(long, default_value = "f32")]
    pub precision: mann_core::Precision,
    /// Window size, WIDTHxHEIGHT (logical pixels).
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    pub size: (u32, u32),
    /// The camera preset to start with: follow, side, top or free (keys 1–4 and C switch).
    #[arg(long, value_parser = camera_rig::CameraPreset::parse)]
    pub camera: Option<camera_rig::CameraPreset>,
    /// Open the Network weights view at start (the Network panel toggles it).
    #[arg(long)]
    pub weights: bool,
    /// The ground: flat, hills, steps, or a 16-bit grayscale PNG heightmap.
    #[arg(long, default_value = "flat")]
    pub terrain: String,
    /// With a PNG --terrain: the side of the square it covers, centred at the origin (m).
    #[arg(long)]
    pub terrain_extent_m: Option<f32>,
    /// With a PNG --terrain: the height of pixel value 65535 (m).
    #[arg(long)]
    pub terrain_height_m: Option<f32>,
    /// Start with a crowd of this many dogs besides yours (0 to 256; the Crowd panel changes it).
    #[arg(long, default_value_t = 0, value_parser = parse_crowd)]
    pub crowd: usize,
    /// What the crowd does: follow (your dog, as a loose pack) or wander.
    #[arg(long, default_value = "follow", value_parser = parse_behaviour)]
    pub crowd_behaviour: controller::Behaviour,
    /// The crowd's dogs appear within this distance of yours (m) [default: 6].
    #[arg(long)]
    pub crowd_spawn_radius_m: Option<f32>,
    /// Start with dog N of the crowd shown (as the Crowd panel names them, 1 to --crowd).
    #[arg(long, requires = "crowd")]
    pub select: Option<usize>,
}

impl Args {
    /// Where the model comes from: `--model`, else `MANN_MODEL`, else built in.
    pub fn model_source(&self) -> mann_builtin::Source {
        mann_builtin::Source::resolve(mann_builtin::Asset::Model, self.model.as_deref())
    }

    /// Where the character comes from: `--character`, else `MANN_CHARACTER`, else built in.
    pub fn character_source(&self) -> mann_builtin::Source {
        mann_builtin::Source::resolve(mann_builtin::Asset::Character, self.character.as_deref())
    }
}

fn parse_panel_hz(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(hz) if hz.is_finite() && (0.0..=240.0).contains(&hz) => Ok(hz),
        _ => Err(format!("panel rate '{s}' must be a number of redraws per second from 0 (every frame) to 240")),
    }
}

fn parse_crowd_budget(s: &str) -> Result<gfx::CrowdBudget, String> {
    match s {
        "auto" => Ok(gfx::CrowdBudget::Auto),
        n => match n.parse::<f32>() {
            Ok(ms) if ms.is_finite() && ms > 0.0 && ms <= 1000.0 => Ok(gfx::CrowdBudget::Ms(ms)),
            _ => Err(format!("crowd budget '{s}' must be auto or a number of milliseconds above 0, at most 1000")),
        },
    }
}

fn parse_triangle_budget(s: &str) -> Result<gfx::TriangleBudget, String> {
    match s {
        "auto" => Ok(gfx::TriangleBudget::Auto),
        "off" => Ok(gfx::TriangleBudget::Off),
        n => match n.parse::<u32>() {
            Ok(n) if n > 0 => Ok(gfx::TriangleBudget::Triangles(n)),
            _ => Err(format!("triangle budget '{s}' must be auto, off or a positive number of triangles")),
        },
    }
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("size '{s}' is not WIDTHxHEIGHT"))?;
    let w: u32 = w.parse().map_err(|_| format!("width '{w}' is not a number"))?;
    let h: u32 = h.parse().map_err(|_| format!("height '{h}' is not a number"))?;
    if !(64..=8192).contains(&w) || !(64..=8192).contains(&h) {
        return Err(format!("size {w}x{h} must be between 64x64 and 8192x8192"));
    }
    Ok((w, h))
}

fn parse_crowd(s: &str) -> Result<usize, String> {
    let n: usize = s.parse().map_err(|_| format!("'{s}' is not a number of dogs"))?;
    if n > sim::MAX_CROWD {
        return Err(format!("{n} dogs: the crowd has at most {}", sim::MAX_CROWD));
    }
    Ok(n)
}

fn parse_behaviour(s: &str) -> Result<controller::Behaviour, String> {
    match s {
        "follow" => Ok(controller::Behaviour::Follow),
        "wander" => Ok(controller::Behaviour::Wander),
        _ => Err(format!("crowd behaviour '{s}' is not follow or wander")),
    }
}

#[cfg(not(target_family = "wasm"))]
fn main() -> anyhow::Result<()> {
    platform::default_software_rasteriser_threads();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,wgpu_core=warn,wgpu_hal=warn,naga=warn".into()),
        )
        .init();
    let args = Args::parse();
    // A bad MANN_KERNEL stops the app before any window opens.
    mann_core::cpu::kernel_from_env()?;
    if let Some(t) = args.exit_after_s
        && !(t.is_finite() && t >= 0.0)
    {
        anyhow::bail!("--exit-after-s {t}: expected a non-negative number of seconds");
    }
    app::run(args)
}

/// The web page: fetches the model and the dog, then runs the same app on the canvas.
#[cfg(target_family = "wasm")]
fn main() {
    platform::main();
}

#[cfg(test)]
mod tests {
    use super::*;
    use mann_builtin::{Asset, Source};

    #[test]
    fn the_flags_win_and_the_built_in_model_loads_without_the_workspace() {
        let a = Args::try_parse_from(["mann-demo"]).unwrap();
        assert_eq!((a.model, a.character), (None, None));
        let a = Args::try_parse_from(["mann-demo", "--model", "m.safetensors", "--character", "c.glb"]).unwrap();
        assert_eq!(a.model_source(), Source::Flag { asset: Asset::Model, path: "m.safetensors".into() });
        assert_eq!(a.character_source(), Source::Flag { asset: Asset::Character, path: "c.glb".into() });
        // What the app starts with when neither flag nor variable is given.
        let m = sim::load_model_from(&Source::BuiltIn(Asset::Model)).unwrap();
        assert_eq!(m.name, "built-in model");
        assert_eq!(m.file_bytes, mann_builtin::MODEL.len() as u64);
        let a = Args::try_parse_from(["mann-demo", "--crowd", "16", "--crowd-behaviour", "wander"]).unwrap();
        assert_eq!((a.crowd, a.crowd_behaviour), (16, controller::Behaviour::Wander));
        assert!(Args::try_parse_from(["mann-demo", "--crowd", "1000000"]).is_err(), "an absurd crowd");
        assert!(Args::try_parse_from(["mann-demo", "--crowd-behaviour", "dance"]).is_err());
        let env = Source::resolve_with(Asset::Model, None, Some("/nonexistent/m.safetensors".into()));
        let e = sim::load_model_from(&env).err().unwrap().to_string();
        assert!(e.contains("MANN_MODEL=/nonexistent/m.safetensors"), "{e}");
    }
}
