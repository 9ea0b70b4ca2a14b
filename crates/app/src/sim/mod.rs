//! The simulation side of the app: input sources → control signal → one
//! fixed 60 Hz character step at a time, decoupled from the render rate,
//! plus the history the Experts plot and the recorder read.
//!
//! [`Sim`] keeps its state private: the panels and the app read and change
//! it through methods. Its parts: the model loading (`model`), the crowd and
//! the selection (`crowd`), the fixed-step clock (`step`), the rings the
//! views read (`history`) and the ground (`ground`).

mod crowd;
mod ground;
mod history;
mod model;
mod step;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;

use controller::{
    Character, CharacterOptions, ControlSignal, Crowd, CrowdReport, CrowdSettings, Gait, Key, Keyboard, Script,
};
use mann_core::ModelKind;
use motion::Action;
use terrain::Terrain;

use crate::record::Recorder;

pub use ground::{TerrainChoice, ground_under_paws, load_terrain};
pub use history::{FOOTFALL_S, FootfallHistory, GatingHistory, HISTORY_S};
pub use model::{LoadedModel, ModelSummary, load_model_as, load_model_bytes};
#[cfg(test)]
pub use model::{load_model, load_model_from};
pub use step::{MAX_CATCH_UP_S, STEP_BUDGET_S};

/// The network's frame rate (the paper's 60 Hz).
pub const STEP_S: f64 = 1.0 / motion::MANN_FPS as f64;
/// A displayed paw site this close to the ground counts as planted in the
/// Footfall view's measured strip: the training labels' contact height.
pub use motion::contacts::PLANTED_HEIGHT_M;
/// Seconds of motion Record saves.
pub const RECORD_S: f64 = 20.0;
/// Most dogs the Crowd panel offers (the user's dog not counted). In the
/// web page 16: on one thread beside a software WebGL2, 16 dogs kept real
/// time (0.997) where 32 fell to 0.94 and 64 to 0.69 (docs/web.md).
pub const MAX_CROWD: usize = if cfg!(target_family = "wasm") { 16 } else { 256 };

/// Which dog the views (Experts, Actions readout, Footfalls, weights,
/// camera) show: the user's, or one of the crowd's. The user's dog is
/// steered by the keys and the pad whatever is selected.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Selection {
    #[default]
    User,
    /// Index into [`Sim::crowd_dogs`].
    Crowd(usize),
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
    /// The user's dog (not part of the crowd: it leads it).
    character: Character,
    /// The other dogs, sharing the user's network; stepped right after the user's dog.
    crowd: Crowd,
    /// The crowd's last step (timings, rejected frames).
    crowd_report: CrowdReport,
    selection: Selection,
    model_info: ModelSummary,
    keyboard: Keyboard,
    /// The active gamepad's signal, as the platform last read it (`None`: no pad).
    pad: Option<ControlSignal>,
    script: Option<(PathBuf, Script)>,
    ui: UiRequests,
    paused: bool,
    slow_motion: bool,
    /// Steps owed to real time, in seconds.
    accumulator_s: f64,
    /// Simulated seconds the wall clock asked of [`Sim::advance`] (scaled by
    /// slow motion, not counting pauses), and those dropped by the catch-up limit.
    owed_s: f64,
    dropped_s: f64,
    /// [`STEP_BUDGET_S`], changeable for tests that count steps.
    step_budget_s: f64,
    /// Simulated seconds since start or reset (the script's clock).
    time_s: f64,
    steps: u64,
    history: GatingHistory,
    footfalls: FootfallHistory,
    /// Joint indices of the paw sites, in the controller's contact order.
    paws: [Option<usize>; 4],
    /// The loaded model's first expert layer (see [`LoadedModel::first_layer`]).
    first_layer: mann_core::ExpertParams,
    /// Counts model loads, so views built from the model know to rebuild.
    model_serial: u64,
    recorder: Recorder,
    last_signal: ControlSignal,
    source: InputSource,
}

impl Sim {
    pub fn new(model: LoadedModel, script: Option<(PathBuf, Script)>) -> anyhow::Result<Sim> {
        let model_info = ModelSummary::of(&model);
        let (experts, pfnn) = (model_info.experts, model_info.kind == ModelKind::Pfnn);
        let mann = Arc::new(model.mann);
        let mut character = Character::new(mann.clone(), CharacterOptions::default())
            .with_context(|| format!("model {}", model_info.path.display()))?;
        character.reset();
        // The animation budget on: far dogs, and all of them past the
        // budget, update every 2nd, 4th or 8th frame (docs/performance.md).
        let settings = CrowdSettings { lod: controller::LodSettings::default(), ..CrowdSettings::default() };
        let crowd = Crowd::new(mann, CharacterOptions::default(), settings)
            .with_context(|| format!("a crowd with model {}", model_info.path.display()))?;
        let joints = character.joint_names().len();
        let paws = motion::rig::find_paw_sites(character.joint_names());
        Ok(Sim {
            character,
            crowd,
            crowd_report: CrowdReport::default(),
            selection: Selection::User,
            model_info,
            keyboard: Keyboard::new(),
            pad: None,
            script,
            ui: UiRequests::default(),
            paused: false,
            slow_motion: false,
            accumulator_s: 0.0,
            owed_s: 0.0,
            dropped_s: 0.0,
            step_budget_s: STEP_BUDGET_S,
            time_s: 0.0,
            steps: 0,
            history: GatingHistory::new(experts, pfnn),
            footfalls: FootfallHistory::new(),
            paws,
            first_layer: model.first_layer,
            model_serial: 0,
            recorder: Recorder::new(joints, (RECORD_S / STEP_S).round() as usize),
            last_signal: ControlSignal::IDLE,
            source: InputSource::Keyboard,
        })
    }

    /// Swaps in another network for the user's dog and every dog of the
    /// crowd (one shared copy), or fails and keeps the old one for all; the
    /// user's dog restarts from its rest state.
    pub fn replace_model(&mut self, model: LoadedModel) -> anyhow::Result<()> {
        let info = ModelSummary::of(&model);
        let options = *self.character.options();
        let mann = Arc::new(model.mann);
        let mut character =
            Character::new(mann.clone(), options).with_context(|| format!("model {}", info.path.display()))?;
        character.set_terrain(self.character.terrain().cloned());
        // The crowd last: if it refuses the model, nothing has changed yet.
        self.crowd.set_model(mann).with_context(|| format!("model {} for the crowd", info.path.display()))?;
        self.character = character;
        self.history = GatingHistory::new(info.experts, info.kind == ModelKind::Pfnn);
        self.first_layer = model.first_layer;
        self.model_serial += 1;
        self.model_info = info;
        self.reset();
        Ok(())
    }

    /// The ground the dogs stand on (`None`: flat); kept across model loads.
    pub fn set_terrain(&mut self, terrain: Option<Arc<Terrain>>) {
        self.crowd.set_terrain(terrain.clone());
        self.character.set_terrain(terrain);
    }

    pub fn terrain(&self) -> Option<&Arc<Terrain>> {
        self.character.terrain()
    }

    pub fn reset(&mut self) {
        self.character.reset();
        self.history.clear();
        self.footfalls.clear();
        self.recorder.clear();
        self.time_s = 0.0;
        self.accumulator_s = 0.0;
    }

    /// The user's dog (the keys and the pad steer it whatever is selected).
    pub fn character(&self) -> &Character {
        &self.character
    }

    /// Whether the user's dog plants its feet with IK (the View panel's *foot IK*).
    pub fn foot_ik(&self) -> bool {
        self.character.options().ik
    }

    pub fn set_foot_ik(&mut self, on: bool) {
        self.character.options_mut().ik = on;
    }

    /// What the Network panel shows about the loaded model.
    pub fn model_info(&self) -> &ModelSummary {
        &self.model_info
    }

    /// The loaded model's first expert layer (see [`LoadedModel::first_layer`]).
    pub fn first_layer(&self) -> &mann_core::ExpertParams {
        &self.first_layer
    }

    /// Counts model loads, so views built from the model know to rebuild.
    pub fn model_serial(&self) -> u64 {
        self.model_serial
    }

    /// A key of the user's dog went down or up.
    pub fn set_key(&mut self, key: Key, down: bool) {
        self.keyboard.set(key, down);
    }

    /// Every key up (the window lost the focus).
    pub fn release_keys(&mut self) {
        self.keyboard.clear();
    }

    /// Whether the action keys toggle (else they act while held).
    pub fn toggle_actions(&self) -> bool {
        self.keyboard.toggle_actions()
    }

    pub fn set_toggle_actions(&mut self, on: bool) {
        self.keyboard.set_toggle_actions(on);
    }

    /// The active gamepad's signal as the platform read it this frame (`None`: no pad).
    pub fn set_pad_signal(&mut self, signal: Option<ControlSignal>) {
        self.pad = signal;
    }

    /// The Actions panel's holds (an action, a gait), read every step like the keys.
    pub fn ui_requests(&self) -> UiRequests {
        self.ui
    }

    pub fn set_ui_requests(&mut self, requests: UiRequests) {
        self.ui = requests;
    }

    pub fn paused(&self) -> bool {
        self.paused
    }

    pub fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
    }

    pub fn slow_motion(&self) -> bool {
        self.slow_motion
    }

    pub fn set_slow_motion(&mut self, on: bool) {
        self.slow_motion = on;
    }

    /// Simulated seconds since start or reset (the script's clock).
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Steps since start (not reset by [`Sim::reset`]).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated seconds the wall clock asked of [`Sim::advance`] so far.
    pub fn owed_s(&self) -> f64 {
        self.owed_s
    }

    /// Of [`Sim::owed_s`], the seconds the catch-up limit or the budget dropped.
    pub fn dropped_s(&self) -> f64 {
        self.dropped_s
    }

    /// The watched dog's gating weights over the last [`HISTORY_S`].
    pub fn history(&self) -> &GatingHistory {
        &self.history
    }

    /// The watched dog's paw contacts over the last [`FOOTFALL_S`].
    pub fn footfalls(&self) -> &FootfallHistory {
        &self.footfalls
    }

    /// The last [`RECORD_S`] of the user's dog, for Record.
    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }

    /// The control signal of the last step.
    pub fn last_signal(&self) -> ControlSignal {
        self.last_signal
    }

    /// Where the last step's control came from.
    pub fn source(&self) -> InputSource {
        self.source
    }
}

/// Reads a control script for `--script`.
pub fn read_script(path: &Path) -> anyhow::Result<Script> {
    Script::read(path).context("reading the control script")
}
