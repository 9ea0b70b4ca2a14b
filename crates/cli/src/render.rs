//! `mann render`: draw a character offscreen and write a PNG, in its bind
//! pose or, with `--script S.json --at-s T`, in the pose of a headless
//! rollout at time T (on a terrain with `--terrain`); `--bench N` also
//! times N frames. With `--from-s A --to-s B -o OUT.gif` it writes an
//! animated GIF of the rollout instead (`crate::animation`).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, anyhow, bail};
use clap::Args as ClapArgs;
use controller::{CharacterOptions, Script, Terrain};
use motion::MANN_FPS;
use renderer::glam::{Mat4, Vec3};
use renderer::{DebugLines, Model, PoseBinding, Snapshot, View};

use crate::animation;
use crate::assets;
use crate::output::OutputFile;
use crate::terrain::TerrainArgs;

#[derive(ClapArgs)]
pub struct Args {
    /// The glTF character to draw [default: $MANN_CHARACTER, else the built-in dog].
    #[arg(long)]
    pub character: Option<PathBuf>,
    /// Model for `--script` (.safetensors or AI4Animation folder) [default: $MANN_MODEL, else the built-in dog model].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Control script (JSON, as for `mann rollout`): pose the dog from a headless
    /// rollout, at `--at-s` (PNG) or from `--from-s` to `--to-s` (GIF).
    #[arg(long)]
    pub script: Option<PathBuf>,
    /// Time (s) of the rollout to show.
    #[arg(long, requires = "script", conflicts_with_all = ["from_s", "to_s"], allow_hyphen_values = true)]
    pub at_s: Option<f32>,
    /// Pose the character by its own first glTF animation at this time (s), e.g. a
    /// run exported by `mann rollout -o run.glb` given as `--character run.glb` (PNG).
    #[arg(long, requires = "character", conflicts_with_all = ["script", "from_s", "to_s"], allow_hyphen_values = true)]
    pub animation_at_s: Option<f32>,
    /// Animated GIF: first time (s) of the rollout shown.
    #[arg(long, requires_all = ["script", "to_s"], allow_hyphen_values = true)]
    pub from_s: Option<f32>,
    /// Animated GIF: end time (s) of the rollout shown.
    #[arg(long, requires_all = ["script", "from_s"], allow_hyphen_values = true)]
    pub to_s: Option<f32>,
    /// Animated GIF: frames per second, 1 to 50 [default: 15].
    #[arg(long, requires = "from_s")]
    pub fps: Option<u32>,
    /// Image size, WIDTHxHEIGHT [default: 1280x720 for a PNG, 480x270 for a GIF].
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Camera: front, side, top or three-quarter.
    #[arg(long, default_value = "three-quarter")]
    pub view: View,
    /// Draw the skeleton on top (PNG).
    #[arg(long)]
    pub skeleton: bool,
    /// With `--script --at-s`: also draw the root trajectory (past blue, future
    /// green, directions and velocities), paw contacts and the target direction.
    #[arg(long, requires = "at_s")]
    pub debug: bool,
    /// Also render this many frames and report the mean frame time (PNG).
    #[arg(long)]
    pub bench: Option<usize>,
    /// Write the character's coverage instead (PNG): white where it covers a
    /// pixel, black elsewhere, from a camera framed on the skeleton, so two
    /// characters in the same pose share one camera (`mann silhouette`).
    #[arg(long, conflicts_with_all = ["skeleton", "debug", "bench", "from_s", "to_s"])]
    pub mask: bool,
    /// With `--script`, the dog walks on this ground (drawn as well).
    #[command(flatten)]
    pub terrain: TerrainArgs,
    /// Output: a PNG, or a GIF with `--from-s` and `--to-s`.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Size of a PNG when `--size` is not given.
const DEFAULT_PNG_SIZE: (u32, u32) = (1280, 720);

pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("size '{s}' is not WIDTHxHEIGHT"))?;
    let w: u32 = w.parse().map_err(|_| format!("width '{w}' is not a number"))?;
    let h: u32 = h.parse().map_err(|_| format!("height '{h}' is not a number"))?;
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(format!("size {w}x{h} must be between 1x1 and 8192x8192"));
    }
    Ok((w, h))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let is_gif = args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("gif"));
    match (args.from_s, args.to_s) {
        (Some(from_s), Some(to_s)) if is_gif => run_gif(&args, from_s, to_s),
        (Some(_), _) | (_, Some(_)) => {
            bail!("--from-s/--to-s write an animated GIF: the output {} must end in .gif", args.output.display())
        }
        _ if is_gif => bail!(
            "{}: a GIF is an animation; give --script with --from-s and --to-s (or write a .png)",
            args.output.display()
        ),
        _ => run_png(&args),
    }
}

/// `mann render … --from-s A --to-s B -o OUT.gif`: every argument is
/// checked, then the output, model and character are opened, and only then
/// does rendering start.
fn run_gif(args: &Args, from_s: f32, to_s: f32) -> anyhow::Result<()> {
    let fps = args.fps.unwrap_or(animation::DEFAULT_FPS);
    let size = args.size.unwrap_or(animation::DEFAULT_SIZE);
    animation::Plan::check_numbers(from_s, to_s, fps, size)?;
    for (used, flag) in [(args.skeleton, "--skeleton"), (args.bench.is_some(), "--bench")] {
        if used {
            bail!("{flag} is for a PNG; a GIF export shows the dog only");
        }
    }
    let script_path = args.script.clone().context("a GIF export needs --script")?;
    let script = Script::read(&script_path)?;
    let plan =
        animation::Plan { script_path, script, from_s, to_s, fps, size, view: args.view, output: args.output.clone() };
    plan.check_script()?;
    // A bad heightmap fails before the GPU starts.
    let terrain = args.terrain.load()?;
    let output = OutputFile::create(&plan.output)?;
    let dog = assets::dog(&assets::character_source(args.character.as_deref()))?;
    let model = assets::model_source(args.model.as_deref());
    let mut character = assets::character(&model, CharacterOptions::default())?;
    character.set_terrain(terrain.clone());
    tracing::info!(
        frames = plan.frames(),
        model = %model,
        "exporting {} s to {} s of {}",
        from_s,
        to_s,
        plan.script_path.display()
    );
    animation::export(&plan, &mut character, dog, terrain.as_deref(), output)
}

fn run_png(args: &Args) -> anyhow::Result<()> {
    if args.fps.is_some() {
        bail!("--fps is for an animated GIF (--from-s, --to-s)");
    }
    if args.script.is_some() && args.at_s.is_none() {
        bail!("--script needs --at-s (a PNG) or --from-s and --to-s (a GIF)");
    }
    // The ground of the scene; a bad heightmap fails before the GPU starts.
    let terrain = args.terrain.load()?;
    // Roll out before starting the GPU, so a bad script or model fails fast.
    let rollout = match (&args.script, args.at_s) {
        (Some(script), Some(t)) => Some(rollout_pose(args, script, t, terrain.clone())?),
        _ => None,
    };
    let model = assets::dog(&assets::character_source(args.character.as_deref()))?;
    let animated = match (args.animation_at_s, &args.character) {
        (Some(t), Some(path)) => {
            let anim = renderer::NodeAnimation::load_first(path)?
                .with_context(|| format!("{}: the file has no animation for --animation-at-s", path.display()))?;
            if !t.is_finite() || t < 0.0 || t > anim.duration_s {
                bail!("--animation-at-s {t} is outside the animation of {} (0–{} s)", path.display(), anim.duration_s);
            }
            Some(model.world_from_locals(&anim.locals_at(&model, t)))
        }
        _ => None,
    };
    let output = OutputFile::create(&args.output)?;
    let (width, height) = args.size.unwrap_or(DEFAULT_PNG_SIZE);
    let mut snap = Snapshot::new(model, width, height)?;
    snap.set_ground(terrain.as_deref().map(crate::terrain::height_field))?;
    let mut lines = DebugLines::default();
    let world = match (rollout, animated) {
        (_, Some(world)) => {
            // Frame the dog where the animation took it: the skin's first joint's shift.
            let rest = snap.model.rest_world();
            if let Some(&j) = snap.model.skins.first().and_then(|s| s.joints.first()) {
                let shift = (world[j].w_axis - rest[j].w_axis).truncate();
                snap.bounds = (snap.bounds.0 + shift, snap.bounds.1 + shift);
            }
            if args.skeleton {
                let positions: Vec<_> = world.iter().map(|m| m.w_axis.truncate()).collect();
                let parents: Vec<_> = snap.model.nodes.iter().map(|n| n.parent).collect();
                lines.skeleton(&positions, &parents, renderer::lines::colors::SKELETON);
            }
            world
        }
        (Some(rollout), None) => {
            let world = bind_rollout(&snap.model, &rollout)?;
            // Frame and shadow the dog where it walked to.
            let shift = Vec3::new(rollout.root.x, rollout.ground_m, rollout.root.z);
            snap.bounds = (snap.bounds.0 + shift, snap.bounds.1 + shift);
            if args.skeleton {
                let positions: Vec<Vec3> = rollout.world.iter().map(|m| m.w_axis.truncate()).collect();
                lines.skeleton(&positions, &rollout.parents, renderer::lines::colors::SKELETON);
            }
            if args.debug {
                lines.depth_tested.extend_from_slice(&rollout.debug.depth_tested);
                lines.overlay.extend_from_slice(&rollout.debug.overlay);
            }
            world
        }
        (None, None) => {
            let world = snap.model.rest_world();
            if args.skeleton {
                let positions: Vec<_> = world.iter().map(|m| m.w_axis.truncate()).collect();
                let parents: Vec<_> = snap.model.nodes.iter().map(|n| n.parent).collect();
                lines.skeleton(&positions, &parents, renderer::lines::colors::SKELETON);
            }
            world
        }
    };
    if args.mask {
        let joints = skeleton_positions(&snap.model, &world);
        let camera = Snapshot::camera_on_skeleton(args.view, &joints, SKELETON_MARGIN_M);
        let mask = snap.render_masks(&[(&world, camera)])?.remove(0);
        write_png(&output, &args.output, &renderer::image::DynamicImage::ImageLuma8(mask))?;
        output.commit()?;
        tracing::info!(path = %args.output.display(), width, height, "mask written");
        return Ok(());
    }
    let camera = snap.camera(args.view);
    let image = snap.render(&world, &camera, &lines)?;
    write_png(&output, &args.output, &renderer::image::DynamicImage::ImageRgba8(image))?;
    output.commit()?;
    tracing::info!(path = %args.output.display(), width, height, adapter = %snap.gpu.adapter_summary(), "rendered");
    if let Some(frames) = args.bench {
        if frames == 0 {
            return Err(anyhow!("--bench needs at least one frame"));
        }
        // Each frame is recorded, submitted and read back, as a screenshot would be.
        let start = Instant::now();
        for _ in 0..frames {
            snap.render(&world, &camera, &lines)?;
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / frames as f64;
        println!("{ms:.2} ms per frame ({width}x{height}, {frames} frames, {})", snap.gpu.adapter_summary());
    }
    Ok(())
}

/// How far beyond its joints a character's mesh reaches at most (ear tips,
/// paw pads, the coat around the spine), m: the margin of a mask's camera.
pub const SKELETON_MARGIN_M: f32 = 0.15;

/// World positions of the model's skinned joints in the pose `world`
/// (node world transforms): what a mask's camera frames.
pub fn skeleton_positions(model: &Model, world: &[Mat4]) -> Vec<Vec3> {
    model.skins.iter().flat_map(|s| &s.joints).filter_map(|&j| world.get(j)).map(|m| m.w_axis.truncate()).collect()
}

/// Writes `image` as a PNG into `output` (named `path` in errors).
pub fn write_png(
    output: &OutputFile,
    path: &std::path::Path,
    image: &renderer::image::DynamicImage,
) -> anyhow::Result<()> {
    let mut w = std::io::BufWriter::new(output.file());
    image.write_to(&mut w, renderer::image::ImageFormat::Png).with_context(|| format!("writing {}", path.display()))?;
    std::io::Write::flush(&mut w).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The character's pose after a headless rollout.
struct Rollout {
    names: &'static [&'static str],
    /// Joint world matrices at the shown frame.
    world: Vec<Mat4>,
    /// The same right after `reset`: standing idle at the origin.
    standing: Vec<Mat4>,
    parents: Vec<Option<usize>>,
    root: Vec3,
    /// Height of the ground under the dog (0 on flat ground).
    ground_m: f32,
    /// Trajectory, contacts and target direction at the shown frame.
    debug: DebugLines,
}

/// Runs `script` from a reset for the frames up to `t_s` on `terrain`, as `mann rollout` does.
fn rollout_pose(
    args: &Args,
    script_path: &std::path::Path,
    t_s: f32,
    terrain: Option<Arc<Terrain>>,
) -> anyhow::Result<Rollout> {
    let script = Script::read(script_path)?;
    if !t_s.is_finite() || t_s < 0.0 || t_s > script.duration_s() {
        bail!("--at-s {t_s} is outside {} (0–{} s)", script_path.display(), script.duration_s());
    }
    let model = assets::model_source(args.model.as_deref());
    let mut character = assets::character(&model, CharacterOptions::default())?;
    character.set_terrain(terrain.clone());
    character.reset();
    let standing = character.standing_world_matrices().to_vec();
    // Frame f shows the state after the step at f / 60 s (as in `mann rollout`).
    let frames = ((t_s * MANN_FPS).round() as usize).max(1);
    for f in 0..frames {
        let _ = character.step(&script.signal_at(f as f32 / MANN_FPS));
    }
    tracing::info!(frames, model = %model, root = ?character.root_position(), "rolled out");
    let t = character.trajectory();
    // The trajectory is the network's, on flat ground: drawn on the terrain's surface.
    let on_ground = |p: Vec3| match &terrain {
        Some(g) => Vec3::new(p.x, g.height(p.x, p.z), p.z),
        None => p,
    };
    let points: Vec<Vec3> = (0..t.len()).map(|i| on_ground(t.position(i))).collect();
    let directions: Vec<Vec3> = (0..t.len()).map(|i| t.direction(i)).collect();
    let velocities: Vec<Vec3> = (0..t.len()).map(|i| t.velocity(i)).collect();
    let mut debug = DebugLines::default();
    debug.trajectory(&points, &directions, &velocities, t.current());
    let joints = character.joint_positions();
    let paws = motion::skeleton::mann::PAWS.map(|j| joints[j]);
    debug.contacts(&paws, &character.contacts());
    debug.arrow(
        on_ground(character.root_position()),
        character.target_direction(),
        0.5,
        renderer::lines::colors::TARGET,
    );
    Ok(Rollout {
        debug,
        names: character.joint_names(),
        world: character.joint_world_matrices().to_vec(),
        standing,
        parents: character.parents().to_vec(),
        root: character.root_position(),
        ground_m: character.ground_height_m(),
    })
}

/// Node world transforms of `model` for the rollout's pose, bound through
/// the character's standing pose (see [`PoseBinding::for_skeleton`]).
fn bind_rollout(model: &Model, rollout: &Rollout) -> anyhow::Result<Vec<Mat4>> {
    let binding = PoseBinding::for_skeleton(model, rollout.names, &rollout.standing)
        .with_context(|| format!("binding the rollout's pose to {}", model.source.display()))?;
    let mut world = Vec::new();
    binding.node_world(model, &rollout.world, &mut world);
    Ok(world)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rollout_in_its_standing_pose_shows_the_bind_pose_where_the_dog_stands() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/dog.glb");
        let model = Model::load(&path).unwrap();
        let names = &motion::MANN_JOINTS;
        // A standing pose in some other frame convention (every joint turned
        // by its own rotation), then the same pose walked 2 m forward.
        let rest = renderer::Pose::rest_of(&model);
        let standing: Vec<Mat4> = names
            .iter()
            .enumerate()
            .map(|(i, n)| rest.get(n).unwrap() * Mat4::from_rotation_x(0.3 * i as f32))
            .collect();
        let walked: Vec<Mat4> = standing.iter().map(|m| Mat4::from_translation(Vec3::Z * 2.0) * *m).collect();
        let rollout = Rollout {
            names,
            world: walked,
            standing,
            parents: vec![],
            root: Vec3::Z * 2.0,
            ground_m: 0.0,
            debug: DebugLines::default(),
        };
        let world = bind_rollout(&model, &rollout).unwrap();
        for n in names {
            let i = model.node_index(n).unwrap();
            let want = Mat4::from_translation(Vec3::Z * 2.0) * model.rest_world()[i];
            assert!(world[i].abs_diff_eq(want, 1e-4), "{n}: {} vs {want}", world[i]);
        }
    }

    fn args(script: &str, at_s: f32) -> Args {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        Args {
            character: Some(root.join("assets/dog.glb")),
            model: None,
            script: Some(root.join(script)),
            at_s: Some(at_s),
            animation_at_s: None,
            from_s: None,
            to_s: None,
            fps: None,
            size: Some((64, 48)),
            view: View::Side,
            skeleton: false,
            debug: false,
            bench: None,
            mask: false,
            terrain: TerrainArgs::default(),
            output: std::env::temp_dir().join("mann-render-test.png"),
        }
    }

    #[test]
    fn the_built_in_model_trots_the_project_dog_upright_with_its_ears_up() {
        let a = args("assets/scripts/trot-sit.json", 3.0);
        let model = Model::load(a.character.as_ref().unwrap()).unwrap();
        let rollout = rollout_pose(&a, a.script.as_deref().unwrap(), 3.0, None).unwrap();
        assert!(rollout.root.z > 1.0, "after 2 s of trot the dog is at {}", rollout.root);
        let world = bind_rollout(&model, &rollout).unwrap();
        let mut palette = Vec::new();
        model.palette_from_world(&world, Mat4::IDENTITY, &mut palette);
        let head = model.node_index("Head").unwrap();
        let verts = &model.primitives[0].vertices;
        let skinned: Vec<Vec3> = verts.iter().map(|v| renderer::skin_position(v, &palette)).collect();
        let (lo, hi) = skinned.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), p| (l.min(*p), h.max(*p)));
        // Paws on the ground, a dog's height, around the root.
        assert!(lo.y.abs() < 0.06, "lowest vertex at {} m", lo.y);
        assert!((0.45..0.9).contains(&hi.y), "highest vertex at {} m", hi.y);
        let centre = (lo + hi) * 0.5;
        assert!((centre.x - rollout.root.x).abs() < 0.3 && (centre.z - rollout.root.z).abs() < 0.5, "{centre}");
        // The head frame is aligned: the bind pose's highest vertex (an ear
        // tip) still stands well above the head joint, not flipped under it.
        let mut rest_palette = Vec::new();
        model.palette_from_world(&model.rest_world(), Mat4::IDENTITY, &mut rest_palette);
        let ear = (0..verts.len())
            .max_by(|&a, &b| {
                let y = |k: usize| renderer::skin_position(&verts[k], &rest_palette).y;
                y(a).total_cmp(&y(b))
            })
            .unwrap();
        let head_y = world[head].w_axis.y;
        assert!(skinned[ear].y > head_y + 0.05, "ear tip at {} m, head joint at {head_y} m", skinned[ear].y);
    }

    #[test]
    fn on_the_hills_the_dog_is_posed_on_the_ground() {
        let mut a = args("assets/scripts/trot-sit.json", 3.0);
        a.terrain = TerrainArgs { terrain: Some("hills".into()), ..Default::default() };
        let hills = a.terrain.load().unwrap().unwrap();
        let model = Model::load(a.character.as_ref().unwrap()).unwrap();
        let rollout = rollout_pose(&a, a.script.as_deref().unwrap(), 3.0, Some(hills.clone())).unwrap();
        let ground = hills.height(rollout.root.x, rollout.root.z);
        assert!(ground > 0.05, "the hills stand above y = 0 here, not at {ground} m");
        assert!((rollout.ground_m - ground).abs() < 0.1, "ground under the body {} m", rollout.ground_m);
        let world = bind_rollout(&model, &rollout).unwrap();
        let mut palette = Vec::new();
        model.palette_from_world(&world, Mat4::IDENTITY, &mut palette);
        // The mesh's lowest point over the ground under it: the paws stand on the hills.
        let clearance = model.primitives[0]
            .vertices
            .iter()
            .map(|v| {
                let p = renderer::skin_position(v, &palette);
                p.y - hills.height(p.x, p.z)
            })
            .fold(f32::INFINITY, f32::min);
        assert!(clearance.abs() < 0.06, "lowest vertex {clearance} m above the hills");
    }

    #[test]
    fn a_time_outside_the_script_is_an_error_naming_it() {
        let a = args("assets/scripts/trot-sit.json", 99.0);
        let e = run(a).unwrap_err().to_string();
        assert!(e.contains("--at-s 99") && e.contains("trot-sit.json"), "{e}");
    }
}
