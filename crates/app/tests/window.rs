//! The app end to end under a virtual X server: `mann-demo` follows a short
//! control script on the built-in steps terrain, writes a screenshot of its
//! window and exits with status 0; the screenshot shows the dog in the
//! viewport, the panels, the footfall diagram and the network weights, seen
//! through a camera preset, with a crowd of 16 more dogs following it (the
//! views and the camera on dog 1 of the crowd). A bad
//! `--terrain` stops it before any window.
//!
//! Needs `Xvfb` (apt package `xvfb`) and the built-in model; without them
//! the test says it is skipped, except in CI (`CI` set), where it fails.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `None` (skip) when a prerequisite is missing outside CI.
fn prerequisite(what: &str, ok: bool) -> Option<()> {
    if ok {
        return Some(());
    }
    assert!(std::env::var_os("CI").is_none(), "CI must have {what}");
    eprintln!("app_window test skipped: {what} is missing");
    None
}

fn find_in_path(program: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?).map(|d| d.join(program)).find(|p| p.is_file())
}

/// An Xvfb server on the first free display from :90; killed on drop.
struct VirtualDisplay {
    child: Child,
    display: String,
}

impl VirtualDisplay {
    fn start(xvfb: &Path) -> VirtualDisplay {
        for n in 90..140 {
            if Path::new(&format!("/tmp/.X{n}-lock")).exists() || Path::new(&format!("/tmp/.X11-unix/X{n}")).exists() {
                continue;
            }
            let mut child = Command::new(xvfb)
                .args([format!(":{n}").as_str(), "-screen", "0", "1280x720x24", "-nolisten", "tcp"])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("start Xvfb");
            let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(10) {
                if let Ok(Some(_)) = child.try_wait() {
                    break; // display taken after all: try the next one
                }
                if socket.exists() {
                    return VirtualDisplay { child, display: format!(":{n}") };
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
        panic!("no free X display between :90 and :139 for Xvfb");
    }
}

impl Drop for VirtualDisplay {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn app_follows_a_script_and_screenshots_the_dog_and_the_panels() {
    let xvfb = find_in_path("Xvfb");
    let Some(()) = prerequisite("Xvfb (apt install xvfb)", xvfb.is_some()) else { return };
    let model = std::env::var_os("MANN_DEMO_TEST_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("assets/models/dog.safetensors"));
    let Some(()) = prerequisite(&format!("the model {}", model.display()), model.exists()) else { return };

    let display = VirtualDisplay::start(&xvfb.unwrap());
    let out_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("app_window");
    std::fs::create_dir_all(&out_dir).unwrap();
    let shot = out_dir.join("screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let runtime_dir = out_dir.join("xdg-runtime");
    std::fs::create_dir_all(&runtime_dir).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&runtime_dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    }

    let mut app = Command::new(env!("CARGO_BIN_EXE_mann-demo"))
        .arg("--model")
        .arg(&model)
        .arg("--script")
        .arg(workspace().join("assets/scripts/app-smoke.json"))
        .arg("--screenshot")
        .arg(&shot)
        .args(["--exit-after-s", "2.5", "--weights", "--camera", "top"])
        // The start of `steps` is level and the script stays on it: the
        // terrain's mesh and shader run in the window, the checks hold as on flat ground.
        .args(["--terrain", "steps"])
        // A crowd, and the views on one of its dogs: the top view frames it amid the pack.
        .args(["--crowd", "16", "--crowd-spawn-radius-m", "2.5", "--select", "1"])
        .env("DISPLAY", &display.display)
        .env_remove("WAYLAND_DISPLAY")
        .env("XDG_RUNTIME_DIR", &runtime_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start mann-demo");
    // Software rendering of a debug build is slow; a hang is still a failure.
    let start = Instant::now();
    let status = loop {
        if let Some(status) = app.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > Duration::from_secs(300) {
            let _ = app.kill();
            let _ = app.wait();
            panic!("mann-demo did not exit within 300 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let output = app.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    println!("{stdout}");
    assert!(status.success(), "mann-demo exited with {status}\nstdout:\n{stdout}\nstderr:\n{stderr}");
    // `--exit-after-s` ends with one JSON line of run figures on stdout.
    let summary: serde_json::Value = stdout
        .lines()
        .last()
        .and_then(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no JSON summary line on stdout:\n{stdout}"));
    let number = |k: &str| summary[k].as_f64().unwrap_or_else(|| panic!("summary lacks `{k}`: {summary}"));
    assert!(number("simulated_s") >= 2.5, "{summary}");
    assert!(number("frames") >= 1.0 && number("fps") > 0.0 && number("wall_s") > 0.0, "{summary}");
    assert!(number("sim_steps_per_s") > 0.0, "{summary}");
    let rtf = number("real_time_factor");
    assert!(rtf > 0.0 && rtf <= 1.0, "{summary}");
    assert!(summary["adapter"].as_str().is_some_and(|a| !a.is_empty()), "{summary}");
    let views: Vec<&str> = summary["views"].as_array().into_iter().flatten().filter_map(|v| v.as_str()).collect();
    for view in ["experts", "footfall", "weights", "camera"] {
        assert!(views.contains(&view), "the {view} view is not shown: {summary}");
    }
    // The top preset looks down on the dog (the free orbit's pitch is 0.3).
    assert_eq!(summary["camera"], "top", "{summary}");
    assert!(number("camera_pitch_rad") > 1.2, "the camera does not look down: {summary}");
    assert_eq!(summary["terrain"], "steps", "{summary}");
    assert_eq!(summary["dogs"], 16, "the crowd: {summary}");
    assert_eq!(summary["crowd_behaviour"], "follow", "{summary}");
    assert_eq!(summary["selected"], 1, "the views show dog 1: {summary}");
    assert!(number("crowd_ms_per_step") > 0.0, "the crowd was stepped: {summary}");
    // Levels of detail are on by default: a budget, and every dog at some interval.
    assert!(number("crowd_budget_ms") > 0.0, "the animation budget is on: {summary}");
    let per_interval: u64 =
        summary["crowd_dogs_per_interval"].as_array().unwrap().iter().filter_map(|v| v.as_u64()).sum();
    assert_eq!(per_interval, 16, "every crowd dog has an update interval: {summary}");
    // On a software rasteriser (lavapipe here) the triangle budget gives
    // the user's dog full detail and the others less, and the crowd's
    // step one thread.
    if summary["adapter"].as_str().is_some_and(|a| a.contains("llvmpipe")) {
        let last = &summary["last_frame"];
        let count = |k: &str| last[k].as_u64().unwrap_or(0);
        let (drawn, less) = (count("drawn"), count("reduced") + count("coarse"));
        assert!(drawn >= 2 && less >= 1 && less < drawn, "levels of detail in the last frame: {summary}");
        assert!(last["triangles"].as_u64().unwrap_or(u64::MAX) < drawn * 14_700, "{summary}");
        assert_eq!(number("crowd_threads"), 1.0, "the software rasteriser's crowd threads: {summary}");
    }
    assert!(views.contains(&"crowd"), "no Crowd panel: {summary}");
    // The status the web page exposes (the browser test clicks the Sit
    // button where it says and crops the Experts plot it names).
    let status = &summary["status"];
    let sit: Vec<f64> = status["buttons"]["sit"].as_array().into_iter().flatten().filter_map(|v| v.as_f64()).collect();
    assert!(sit.len() == 2 && sit[0] < 340.0 && sit[1] < 200.0, "the Sit button is not in the Actions panel: {status}");
    let plot: Vec<f64> = status["experts_plot"].as_array().into_iter().flatten().filter_map(|v| v.as_f64()).collect();
    assert!(plot.len() == 4 && plot[1] > 400.0 && plot[3] <= 720.0, "the Experts plot is not at the bottom: {status}");
    let weights: f64 = status["actions"].as_object().into_iter().flatten().filter_map(|(_, w)| w.as_f64()).sum();
    assert!((weights - 1.0).abs() < 0.2, "the action weights of the status sum to {weights}: {status}");

    let image = image::open(&shot).unwrap_or_else(|e| panic!("{}: {e}", shot.display())).to_rgb8();
    assert_eq!(image.dimensions(), (1280, 720), "the screenshot is not the 1280×720 window");
    let (w, h) = image.dimensions();

    // Left panel (egui's dark theme with light text): dark background, some
    // bright glyph pixels, and real structure.
    let panel = region(&image, 0, 0, 220, h - 20);
    assert!(panel.mean_luma < 80.0, "the left panel is not there (mean luma {:.0})", panel.mean_luma);
    assert!(panel.bright_share > 0.01, "the left panel has no text ({:.3} bright)", panel.bright_share);
    assert!(panel.luma_std > 15.0, "the left panel is flat (luma σ {:.1})", panel.luma_std);

    // Bottom panel: the expert plot's coloured lines.
    let plot = region(&image, 360, h - 190, 760, h - 30);
    assert!(plot.saturated_share > 0.01, "no coloured plot lines in the Experts panel ({:.4})", plot.saturated_share);

    // Bottom right: the footfall diagram's stance bars, orange for the fore
    // paws (upper rows) and blue for the hind paws (lower rows).
    let fore = share(&image, (w - 250, h - 190, w - 10, h - 110), [240, 150, 50]);
    let hind = share(&image, (w - 250, h - 110, w - 10, h - 30), [60, 170, 250]);
    println!("footfall bars: {fore:.3} of the fore rows, {hind:.3} of the hind rows");
    assert!(fore > 0.03 && hind > 0.03, "no footfall bars: {fore:.3} fore, {hind:.3} hind");

    // Top right: the network weights, red (positive) and blue (negative).
    let (red, blue) = weight_colours(&image, (w - 200, 60, w - 20, 250));
    println!("weights image: {red:.3} red, {blue:.3} blue");
    assert!(red > 0.1 && blue > 0.1, "no weights image: {red:.3} red, {blue:.3} blue");

    // Viewport centre (left of the weights): the dog (a warm brown coat) on the grey ground and sky.
    let view = region(&image, 420, 60, w - 360, h - 240);
    assert!(view.luma_std > 10.0, "the viewport is flat: only the clear colour? (σ {:.1})", view.luma_std);
    assert!(view.warm_share > 0.01, "no dog in the viewport ({:.4} of its pixels are coat-coloured)", view.warm_share);
    // The crowd: several separate coat-coloured shapes in the viewport (left of the weights).
    let dogs = warm_blobs(&image, (320, 10, w - 240, h - 220), 120);
    println!("coat-coloured shapes in the viewport: {dogs}");
    assert!(dogs >= 2, "a crowd of 16 should put more than one dog in the picture, found {dogs} coat-coloured shapes");
}

#[test]
fn a_bad_heightmap_stops_the_app_before_a_window_with_the_file_named() {
    let model = workspace().join("assets/models/dog.safetensors");
    let Some(()) = prerequisite(&format!("the model {}", model.display()), model.exists()) else { return };
    let not_png = workspace().join("assets/scripts/app-smoke.json");
    let missing = PathBuf::from("/no/such/heightmap.png");
    for (terrain, sizes, expected) in [
        (not_png.display().to_string(), true, "not a readable PNG"),
        (missing.display().to_string(), true, "heightmap.png"),
        (not_png.display().to_string(), false, "--terrain-extent-m"),
    ] {
        let mut command = Command::new(env!("CARGO_BIN_EXE_mann-demo"));
        command.arg("--model").arg(&model).args(["--terrain", &terrain]);
        if sizes {
            command.args(["--terrain-extent-m", "10", "--terrain-height-m", "1"]);
        }
        // No display: the error must come before the app asks for one.
        let output = command.env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().expect("start mann-demo");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{terrain}: exited with success");
        assert!(stderr.contains(expected) && stderr.contains(&terrain), "{terrain}: {stderr}");
        assert!(!stderr.contains("display"), "{terrain}: got as far as the display: {stderr}");
    }
}

struct Stats {
    mean_luma: f64,
    luma_std: f64,
    bright_share: f64,
    saturated_share: f64,
    warm_share: f64,
}

fn region(image: &image::RgbImage, x0: u32, y0: u32, x1: u32, y1: u32) -> Stats {
    let (mut n, mut sum, mut sum2, mut bright, mut saturated, mut warm) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for y in y0..y1 {
        for x in x0..x1 {
            let [r, g, b] = image.get_pixel(x, y).0.map(f64::from);
            let luma = 0.299 * r + 0.587 * g + 0.114 * b;
            n += 1.0;
            sum += luma;
            sum2 += luma * luma;
            bright += f64::from(u8::from(luma > 150.0));
            let spread = r.max(g).max(b) - r.min(g).min(b);
            saturated += f64::from(u8::from(spread > 80.0));
            warm += f64::from(u8::from(r - b > 40.0 && r > g));
        }
    }
    let mean = sum / n;
    Stats {
        mean_luma: mean,
        luma_std: (sum2 / n - mean * mean).max(0.0).sqrt(),
        bright_share: bright / n,
        saturated_share: saturated / n,
        warm_share: warm / n,
    }
}

/// Connected shapes (4-neighbours) of at least `min_pixels` coat-coloured
/// pixels (as `Stats::warm_share` counts them) in `(x0, y0, x1, y1)`.
fn warm_blobs(image: &image::RgbImage, (x0, y0, x1, y1): (u32, u32, u32, u32), min_pixels: usize) -> usize {
    let (w, h) = ((x1 - x0) as usize, (y1 - y0) as usize);
    let warm: Vec<bool> = (0..w * h)
        .map(|i| {
            let [r, g, b] = image.get_pixel(x0 + (i % w) as u32, y0 + (i / w) as u32).0.map(i32::from);
            r - b > 40 && r > g
        })
        .collect();
    let mut seen = vec![false; w * h];
    let mut stack = Vec::new();
    let mut blobs = 0;
    for start in 0..w * h {
        if !warm[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut size = 0;
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = (i % w, i / w);
            let neighbours =
                [(x > 0, i.wrapping_sub(1)), (x + 1 < w, i + 1), (y > 0, i.wrapping_sub(w)), (y + 1 < h, i + w)];
            for (inside, j) in neighbours {
                if inside && warm[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        blobs += usize::from(size >= min_pixels);
    }
    blobs
}

/// Share of the pixels in `(x0, y0, x1, y1)` within 12 of `rgb` in every channel.
fn share(image: &image::RgbImage, (x0, y0, x1, y1): (u32, u32, u32, u32), rgb: [u8; 3]) -> f64 {
    let mut hits = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let p = image.get_pixel(x, y).0;
            hits += u32::from(p.iter().zip(rgb).all(|(&a, b)| a.abs_diff(b) <= 12));
        }
    }
    f64::from(hits) / f64::from((x1 - x0) * (y1 - y0))
}

/// Shares of clearly red and clearly blue pixels (the weights' colour map).
fn weight_colours(image: &image::RgbImage, (x0, y0, x1, y1): (u32, u32, u32, u32)) -> (f64, f64) {
    let (mut red, mut blue) = (0, 0);
    for y in y0..y1 {
        for x in x0..x1 {
            let [r, _, b] = image.get_pixel(x, y).0.map(i32::from);
            red += u32::from(r - b > 30);
            blue += u32::from(b - r > 30);
        }
    }
    let n = f64::from((x1 - x0) * (y1 - y0));
    (f64::from(red) / n, f64::from(blue) / n)
}

/// `MANN_KERNEL` reaches the app: a word that is no kernel, or one this CPU
/// lacks, stops it before a window with the variable and the choices named.
#[test]
fn a_bad_mann_kernel_stops_the_app_before_a_window() {
    let lacking = mann_core::Kernel::ALL.into_iter().find(|k| !k.is_supported()).map(|k| k.name());
    for bad in ["sse9"].into_iter().chain(lacking) {
        let output = Command::new(env!("CARGO_BIN_EXE_mann-demo"))
            .env("MANN_KERNEL", bad)
            .env_remove("DISPLAY")
            .env_remove("WAYLAND_DISPLAY")
            .output()
            .expect("start mann-demo");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "MANN_KERNEL={bad}: exited with success");
        assert!(stderr.contains(&format!("MANN_KERNEL={bad}")) && stderr.contains("portable"), "{stderr}");
        assert!(!stderr.contains("display"), "MANN_KERNEL={bad}: got as far as the display: {stderr}");
    }
}
