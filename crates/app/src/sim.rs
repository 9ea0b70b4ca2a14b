//! The simulation side of the app: input sources → control signal → one
//! fixed 60 Hz character step at a time, decoupled from the render rate,
//! plus the history the Experts plot and the recorder read.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use glam::Mat4;

use controller::{Character, CharacterOptions, ControlSignal, Gait, Gamepads, Keyboard, Script};
use motion::Action;

use crate::record::Recorder;

/// The network's frame rate (the paper's 60 Hz).
pub const STEP_S: f64 = 1.0 / 60.0;
/// Seconds of gating weights the Experts plot shows.
pub const HISTORY_S: f64 = 10.0;
/// Seconds of motion Record saves.
pub const RECORD_S: f64 = 20.0;
/// A frame catches up on at most this much simulated time, however slowly
/// the window draws (a software renderer at 4 fps owes 0.25 s a frame, and
/// a network step costs well under 1 ms, so the dog still keeps real time).
/// Only a longer stall (a dragged window, a debugger) is dropped, and
/// counted in [`Sim::dropped_s`], so the Network panel can show it.
pub const MAX_CATCH_UP_S: f64 = 0.25;
const MAX_STEPS_PER_FRAME: u32 = (MAX_CATCH_UP_S * 60.0) as u32;
/// Slow motion runs the simulation at this fraction of real time.
const SLOW_MOTION: f64 = 0.25;

/// A loaded network and where it came from (for the Network panel).
pub struct LoadedModel {
    pub mann: mann_core::Mann,
    pub path: PathBuf,
    pub name: String,
    pub file_bytes: u64,
}

/// Loads the model from where the command line, the environment or the
/// built-in copy says (see `mann_builtin`).
pub fn load_model_from(source: &mann_builtin::Source) -> anyhow::Result<LoadedModel> {
    let Some(path) = source.path() else {
        let params = mann_builtin::load_model(source)?;
        let mann = mann_core::Mann::new(&params, mann_core::Precision::F32)
            .with_context(|| format!("building the network of the {source}"))?;
        let name = source.asset().builtin_name().to_string();
        return Ok(LoadedModel { mann, path: source.name(), name, file_bytes: source.bytes_len() });
    };
    // A missing path says whether the flag or the environment named it.
    source.check_exists()?;
    load_model(path)
}

/// Loads a project safetensors file or an AI4Animation parameter folder.
pub fn load_model(path: &Path) -> anyhow::Result<LoadedModel> {
    if !path.exists() {
        anyhow::bail!(
            "no model at {}: pass --model with a project .safetensors file or an AI4Animation parameter folder",
            path.display()
        );
    }
    let params = mann_core::io::load_model(path).with_context(|| format!("loading model {}", path.display()))?;
    let mann = mann_core::Mann::new(&params, mann_core::Precision::F32)
        .with_context(|| format!("building the network of {}", path.display()))?;
    let file_bytes = if path.is_dir() {
        std::fs::read_dir(path).map(|d| d.filter_map(|e| e.ok()?.metadata().ok()).map(|m| m.len()).sum()).unwrap_or(0)
    } else {
        std::fs::metadata(path).map(|m| m.len()).unwrap_or(0)
    };
    let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
    Ok(LoadedModel { mann, path: path.to_path_buf(), name, file_bytes })
}

/// Ring buffer of the last [`HISTORY_S`] seconds of gating weights.
pub struct GatingHistory {
    pub experts: usize,
    capacity: usize,
    /// `capacity × experts`, oldest first starting at `start`.
    weights: Vec<f32>,
    times_s: Vec<f64>,
    start: usize,
    len: usize,
}

impl GatingHistory {
    pub fn new(experts: usize) -> GatingHistory {
        let capacity = (HISTORY_S / STEP_S).round() as usize;
        GatingHistory {
            experts,
            capacity,
            weights: vec![0.0; capacity * experts],
            times_s: vec![0.0; capacity],
            start: 0,
            len: 0,
        }
    }

    pub fn clear(&mut self) {
        self.start = 0;
        self.len = 0;
    }

    pub fn push(&mut self, t_s: f64, gating: &[f32]) {
        let slot = crate::record::ring_push(&mut self.start, &mut self.len, self.capacity);
        let k = self.experts;
        let n = gating.len().min(k);
        self.weights[slot * k..slot * k + n].copy_from_slice(&gating[..n]);
        self.times_s[slot] = t_s;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// The `i`-th oldest sample: time and weights.
    pub fn get(&self, i: usize) -> (f64, &[f32]) {
        let slot = (self.start + i) % self.capacity;
        (self.times_s[slot], &self.weights[slot * self.experts..(slot + 1) * self.experts])
    }
}

/// Where this frame's control comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputSource {
    Keyboard,
    Gamepad,
    Script,
}

/// Requests from the Actions panel, latched until changed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UiRequests {
    pub action: Option<Action>,
    pub gait: Option<Gait>,
}

pub struct Sim {
    pub character: Character,
    pub model_info: ModelSummary,
    pub keyboard: Keyboard,
    pub gamepads: Gamepads,
    pub script: Option<(PathBuf, Script)>,
    pub ui: UiRequests,
    pub paused: bool,
    pub slow_motion: bool,
    /// Steps owed to real time, in seconds.
    accumulator_s: f64,
    /// Simulated seconds the wall clock asked of [`Sim::advance`] (scaled by
    /// slow motion, not counting pauses), and those dropped by the catch-up limit.
    pub owed_s: f64,
    pub dropped_s: f64,
    /// Simulated seconds since start or reset (the script's clock).
    pub time_s: f64,
    pub steps: u64,
    pub history: GatingHistory,
    pub recorder: Recorder,
    pub last_signal: ControlSignal,
    pub source: InputSource,
}

/// What the Network panel shows about the model.
#[derive(Clone, Debug)]
pub struct ModelSummary {
    pub name: String,
    pub path: PathBuf,
    pub file_bytes: u64,
    pub experts: usize,
    pub hidden: usize,
    pub inputs: usize,
    pub outputs: usize,
    pub expert_weight_bytes: usize,
}

impl Sim {
    pub fn new(model: LoadedModel, script: Option<(PathBuf, Script)>) -> anyhow::Result<Sim> {
        let model_info = summary(&model);
        let experts = model_info.experts;
        let mut character = Character::new(model.mann, CharacterOptions::default())
            .with_context(|| format!("model {}", model_info.path.display()))?;
        character.reset();
        let joints = character.joint_names().len();
        Ok(Sim {
            character,
            model_info,
            keyboard: Keyboard::new(),
            gamepads: Gamepads::new(),
            script,
            ui: UiRequests::default(),
            paused: false,
            slow_motion: false,
            accumulator_s: 0.0,
            owed_s: 0.0,
            dropped_s: 0.0,
            time_s: 0.0,
            steps: 0,
            history: GatingHistory::new(experts),
            recorder: Recorder::new(joints, (RECORD_S / STEP_S).round() as usize),
            last_signal: ControlSignal::IDLE,
            source: InputSource::Keyboard,
        })
    }

    /// Swaps in another network; the dog restarts from its rest state.
    pub fn replace_model(&mut self, model: LoadedModel) -> anyhow::Result<()> {
        let info = summary(&model);
        let options = *self.character.options();
        let character =
            Character::new(model.mann, options).with_context(|| format!("model {}", info.path.display()))?;
        self.character = character;
        self.history = GatingHistory::new(info.experts);
        self.model_info = info;
        self.reset();
        Ok(())
    }

    pub fn reset(&mut self) {
        self.character.reset();
        self.history.clear();
        self.recorder.clear();
        self.time_s = 0.0;
        self.accumulator_s = 0.0;
    }

    /// Simulated time over the time the wall clock asked for (1 when nothing
    /// was dropped; slow motion asks for a quarter, so it stays 1 there too).
    pub fn real_time_factor(&self) -> f64 {
        if self.owed_s > 0.0 { (self.owed_s - self.dropped_s) / self.owed_s } else { 1.0 }
    }

    /// Advances by `dt_s` of real time: as many fixed steps as are due.
    /// Returns the number of steps taken.
    pub fn advance(&mut self, dt_s: f64) -> u32 {
        self.gamepads.poll();
        if self.paused {
            self.accumulator_s = 0.0;
            return 0;
        }
        let owed = dt_s * if self.slow_motion { SLOW_MOTION } else { 1.0 };
        self.owed_s += owed;
        self.accumulator_s += owed;
        let mut steps = 0;
        while self.accumulator_s >= STEP_S {
            if steps == MAX_STEPS_PER_FRAME {
                self.dropped_s += self.accumulator_s;
                self.accumulator_s = 0.0;
                break;
            }
            self.step();
            self.accumulator_s -= STEP_S;
            steps += 1;
        }
        steps
    }

    /// Exactly one 60 Hz step (also the View panel's single step).
    pub fn step(&mut self) {
        let (mut signal, source) = self.control();
        match self.ui.action {
            // Idle and move are what S and W do; the others are requested actions.
            Some(Action::Idle) => signal.move_dir = glam::Vec2::ZERO,
            Some(Action::Move) if signal.move_dir == glam::Vec2::ZERO => signal.move_dir = glam::Vec2::Y,
            Some(Action::Move) | None => {}
            Some(a) => signal.action = Some(a),
        }
        if let Some(g) = self.ui.gait {
            signal.gait = g;
        }
        self.character.step(&signal);
        self.last_signal = signal;
        self.source = source;
        self.time_s += STEP_S;
        self.steps += 1;
        self.history.push(self.time_s, self.character.gating_weights());
        let world: &[Mat4] = self.character.joint_world_matrices();
        self.recorder.push(world, &signal);
    }

    fn control(&self) -> (ControlSignal, InputSource) {
        if let Some((_, script)) = &self.script
            && (self.time_s as f32) < script.duration_s()
        {
            return (script.signal_at(self.time_s as f32), InputSource::Script);
        }
        // A connected pad at rest leaves the keyboard in charge.
        if let Some(s) = self.gamepads.signal()
            && s != ControlSignal::IDLE
        {
            return (s, InputSource::Gamepad);
        }
        (self.keyboard.signal(), InputSource::Keyboard)
    }
}

fn summary(model: &LoadedModel) -> ModelSummary {
    let c = model.mann.config();
    ModelSummary {
        name: model.name.clone(),
        path: model.path.clone(),
        file_bytes: model.file_bytes,
        experts: c.experts,
        hidden: c.hidden,
        inputs: c.inputs,
        outputs: c.outputs,
        expert_weight_bytes: model.mann.expert_weight_bytes(),
    }
}

/// Reads a control script for `--script`.
pub fn read_script(path: &Path) -> anyhow::Result<Script> {
    Script::read(path).context("reading the control script")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn built_in() -> Option<LoadedModel> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/dog.safetensors");
        if !path.exists() {
            assert!(std::env::var_os("CI").is_none(), "CI must have {}", path.display());
            eprintln!("skipped: no built-in model at {}", path.display());
            return None;
        }
        Some(load_model(&path).expect("the built-in model loads"))
    }

    #[test]
    fn steps_are_fixed_60_hz_whatever_the_frame_rate() {
        let Some(model) = built_in() else { return };
        let mut sim = Sim::new(model, None).unwrap();
        sim.gamepads = Gamepads::inert();
        // 100 ms of wall time is 6 steps; the 4 ms left carry over.
        assert_eq!(sim.advance(0.104), 6);
        assert_eq!(sim.advance(0.0134), 1);
        assert_eq!(sim.steps, 7);
        assert!((sim.time_s - 7.0 * STEP_S).abs() < 1e-9);
        // A frame owing a quarter second (4 fps) catches up completely.
        assert_eq!(MAX_STEPS_PER_FRAME, 15);
        let before = sim.time_s;
        assert_eq!(sim.advance(0.25), 15);
        assert!((sim.time_s - before - 0.25).abs() < 1e-9);
        assert_eq!(sim.dropped_s, 0.0);
        // A longer stall runs 15 steps and drops the rest, visibly.
        assert_eq!(sim.advance(1.0), MAX_STEPS_PER_FRAME);
        assert!(sim.dropped_s > 0.74 && sim.dropped_s < 0.77, "{}", sim.dropped_s);
        assert_eq!(sim.advance(0.001), 0);
        sim.paused = true;
        assert_eq!(sim.advance(0.5), 0);
        sim.paused = false;
        sim.slow_motion = true;
        assert_eq!(sim.advance(0.2), 3, "a quarter of 0.2 s is 3 steps");
        assert_eq!(sim.history.len(), sim.steps as usize);
        assert_eq!(sim.recorder.frames(), sim.steps as usize);
        sim.reset();
        assert_eq!((sim.time_s, sim.history.len(), sim.recorder.frames()), (0.0, 0, 0));
    }

    #[test]
    fn a_bad_model_is_an_error_naming_the_file_and_the_dog_keeps_running() {
        let Some(model) = built_in() else { return };
        let mut sim = Sim::new(model, None).unwrap();
        sim.gamepads = Gamepads::inert();
        sim.advance(0.5);
        let before = (sim.time_s, sim.character.root_position(), sim.model_info.name.clone());
        let bad = std::env::temp_dir().join(format!("mann-demo-bad-{}.safetensors", std::process::id()));
        std::fs::write(&bad, b"not a model").unwrap();
        for path in [bad.clone(), PathBuf::from("/no/such/model.safetensors")] {
            let err = load_model(&path).and_then(|m| sim.replace_model(m)).unwrap_err();
            assert!(format!("{err:#}").contains(&path.display().to_string()), "{err:#}");
        }
        std::fs::remove_file(&bad).ok();
        assert_eq!((sim.time_s, sim.character.root_position(), sim.model_info.name.clone()), before);
        assert_eq!(sim.advance(STEP_S * 1.5), 1, "still steps after the failed loads");
    }

    #[test]
    fn the_ui_holds_actions_and_gaits_over_the_keys() {
        let Some(model) = built_in() else { return };
        let mut sim = Sim::new(model, None).unwrap();
        sim.gamepads = Gamepads::inert();
        sim.ui.action = Some(Action::Sit);
        sim.ui.gait = Some(Gait::Canter);
        sim.step();
        assert_eq!(sim.last_signal.action, Some(Action::Sit));
        assert_eq!(sim.last_signal.gait, Gait::Canter);
        sim.ui = UiRequests { action: Some(Action::Move), gait: None };
        sim.step();
        assert_eq!(sim.last_signal.move_dir, glam::Vec2::Y, "move walks forward like W");
        sim.keyboard.set(controller::Key::W, true);
        sim.ui.action = Some(Action::Idle);
        sim.step();
        assert_eq!(sim.last_signal.move_dir, glam::Vec2::ZERO, "idle stops like S");
    }
}
