//! Many dogs, one network: every 60 Hz frame the crowd steers each dog
//! ([`crate::steering`]), prepares every input row into one batch, evaluates
//! the whole batch with ONE [`CrowdEvaluator`] call, and applies each row.
//! The dogs share one [`Mann`] (`Arc`), so the weights exist once whatever
//! the number of dogs. A step allocates nothing; resizing may.
//!
//! Deterministic: the same model, settings (seed, thread count) and leader
//! give the same crowd, frame for frame.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use web_time::Instant;

use glam::{Vec2, Vec3};
use mann_core::{CrowdEvaluator, Mann, ShapeError};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg32;
use terrain::Terrain;

use crate::ControllerError;
use crate::character::{Character, StepReport};
use crate::input::ControlSignal;
use crate::lod::{LodSettings, LodState, MAX_LEVELS};
use crate::network::{StepRejected, check_model};
use crate::settings::CharacterOptions;
use crate::steering::{Behaviour, DogState, Steering, WorldBound};
use motion::MANN_FPS;

pub use crate::MAX_DOGS;
use neighbours::NeighbourGrid;
pub use separation::{BODY_HALF_WIDTH_M, MIN_SEPARATION_M, body_gap_m};
use separation::{Separation, horizontal};

mod neighbours;
mod separation;

/// How a crowd behaves and is set up.
#[derive(Debug, Clone, PartialEq)]
pub struct CrowdSettings {
    pub behaviour: Behaviour,
    /// New dogs appear within this distance of the spawn point (m); grown
    /// as needed to fit them at least a metre apart.
    pub spawn_radius_m: f32,
    /// Seeds every dog's steering and spawn place.
    pub seed: u64,
    /// Threads of the network evaluation (1: the calling thread only).
    pub threads: usize,
    /// The world is the square |x|, |z| ≤ this (m), and within the loaded
    /// terrain's square.
    pub world_half_extent_m: f32,
    /// Update-rate levels of detail ([`crate::lod`]); off by default here,
    /// on by default in the app and `mann crowd`.
    pub lod: LodSettings,
}

impl Default for CrowdSettings {
    fn default() -> Self {
        CrowdSettings {
            behaviour: Behaviour::Follow,
            spawn_radius_m: 6.0,
            seed: 0,
            threads: 2,
            world_half_extent_m: 60.0,
            lod: LodSettings::off(),
        }
    }
}

/// What one crowd frame did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CrowdReport {
    pub frame: u64,
    pub dogs: usize,
    /// Dogs whose frame was rejected ([`StepRejected`]); they kept their state.
    pub rejected: usize,
    /// Wall time of the one batch evaluation (ms).
    pub network_ms: f32,
    /// Steering, preparing the rows, and applying them with post-processing
    /// and the separation pass (ms).
    pub steering_ms: f32,
    pub prepare_ms: f32,
    pub apply_ms: f32,
    /// The separation pass and its measures alone (part of `apply_ms`).
    pub separation_ms: f32,
    /// The whole frame (ms).
    pub total_ms: f32,
    /// Smallest root distance between two dogs (or a dog and the leader)
    /// after the frame (m; infinite with fewer than two).
    pub min_separation_m: f32,
    /// The smallest [`body_gap_m`] between two dogs (or a dog and the
    /// leader) after the frame (m; negative: two bodies overlap; infinite
    /// with fewer than two).
    pub min_body_gap_m: f32,
    /// Pairs that were pushed apart this frame (roots or bodies too close).
    pub separated_pairs: usize,
    /// Dogs the network stepped this frame (the others coasted; the leader
    /// in the batch not counted).
    pub stepped: usize,
    /// Dogs at each update interval of [`LodSettings::intervals`] (all at
    /// the first with levels of detail off).
    pub per_interval: [usize; MAX_LEVELS],
    /// The network + apply budget (ms; 0: levels of detail off), and the
    /// network + apply time this frame took.
    pub budget_ms: f32,
    pub budget_used_ms: f32,
    /// Dogs moved back inside the world this frame.
    pub returned: usize,
    /// The longest any dog has currently been stuck (s).
    pub max_stuck_s: f32,
}

/// N characters stepped together.
pub struct Crowd {
    model: Arc<Mann>,
    settings: CrowdSettings,
    /// A dog warmed up once (standing at the origin); new dogs are its copies.
    template: Character,
    terrain: Option<Arc<Terrain>>,
    evaluator: CrowdEvaluator,
    capacity: usize,
    dogs: Vec<Character>,
    steering: Vec<Steering>,
    states: Vec<DogState>,
    /// The separation pass's working memory.
    separation: Separation,
    /// The steering's neighbour search.
    grid: NeighbourGrid,
    signals: Vec<ControlSignal>,
    inputs: Vec<f32>,
    outputs: Vec<f32>,
    gating: Vec<f32>,
    /// The network rows of the dogs stepping this frame, packed (then the
    /// leader's), and each dog's row in them (`u32::MAX`: coasting).
    batch: Vec<f32>,
    slots: Vec<u32>,
    lod: LodState,
    /// Where the dogs are seen from (the camera); `None`: from the leader.
    viewpoint: Option<Vec3>,
    /// A dog that always steps every frame (the one the user watches).
    selected: Option<usize>,
    /// Dogs ever spawned: seeds the next one's steering.
    spawned: usize,
    frame: u64,
}

/// The user's dog as a crowd frame sees it.
enum Leader<'a> {
    Absent,
    /// Stepped by the caller; followed and kept clear of.
    Stepped(&'a Character),
    /// Stepped in the crowd's batch with this control signal.
    InBatch(&'a mut Character, &'a ControlSignal),
}

impl Leader<'_> {
    fn get(&self) -> Option<&Character> {
        match self {
            Leader::Absent => None,
            Leader::Stepped(c) => Some(c),
            Leader::InBatch(c, _) => Some(c),
        }
    }
}

impl std::fmt::Debug for Crowd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Crowd").field("dogs", &self.dogs.len()).field("frame", &self.frame).finish_non_exhaustive()
    }
}

impl Crowd {
    /// An empty crowd for `model` (checked as [`Character::new`] does); its
    /// evaluation threads start here.
    pub fn new(model: Arc<Mann>, options: CharacterOptions, settings: CrowdSettings) -> Result<Crowd, ControllerError> {
        settings.lod.validate()?;
        let template = Character::new(model.clone(), options)?;
        let evaluator = CrowdEvaluator::new(&model, 1, settings.threads).map_err(ControllerError::Threads)?;
        // Rows for the leader alone, until `resize` adds dogs.
        let (i, o, k) = (template.input_len(), template.output_len(), template.experts());
        Ok(Crowd {
            model,
            settings,
            template,
            terrain: None,
            evaluator,
            capacity: 1,
            dogs: Vec::new(),
            steering: Vec::new(),
            states: Vec::new(),
            separation: Separation::default(),
            grid: NeighbourGrid::default(),
            signals: Vec::new(),
            inputs: vec![0.0; i],
            outputs: vec![0.0; o],
            gating: vec![0.0; k],
            batch: vec![0.0; i],
            slots: Vec::new(),
            lod: LodState::default(),
            viewpoint: None,
            selected: None,
            spawned: 0,
            frame: 0,
        })
    }

    /// Bytes a crowd of `dogs` needs beyond the shared model, for `model`:
    /// the characters (measured on one) plus the batch rows and the
    /// evaluator's working memory. For refusing a crowd before building it.
    pub fn bytes_needed(model: &Mann, dogs: usize) -> u64 {
        let c = model.config();
        let per_dog = Character::bytes_for(model) + std::mem::size_of::<Steering>() + 64;
        let rows = (model.row_inputs() + c.outputs + c.experts) * 4;
        // The evaluator's scratch: a layer input and two hidden rows plus the K-expert stack per dog.
        let scratch = (c.inputs + 2 * c.hidden + c.experts * c.hidden.max(c.outputs)) * 4;
        (dogs as u64) * (per_dog + rows + scratch) as u64
    }

    /// Grows or shrinks the crowd to `dogs`. New dogs stand within the
    /// spawn radius of `around` (at least a metre apart, facing random
    /// ways); removed ones are the last. May allocate; refuses more than
    /// [`MAX_DOGS`].
    pub fn resize(&mut self, dogs: usize, around: Vec3) -> Result<(), ControllerError> {
        if dogs > MAX_DOGS {
            return Err(ControllerError::TooManyDogs { dogs, max: MAX_DOGS });
        }
        // One row more than the dogs: the leader's, for `step_with_leader`.
        if dogs + 1 > self.capacity {
            self.evaluator =
                CrowdEvaluator::new(&self.model, dogs + 1, self.settings.threads).map_err(ControllerError::Threads)?;
            self.capacity = dogs + 1;
        }
        self.dogs.truncate(dogs);
        self.steering.truncate(dogs);
        let world = self.world();
        let centre = world.clamp(Vec2::new(around.x, around.z));
        // Room for everyone at about 1 m² each.
        let radius = self.settings.spawn_radius_m.max(0.0).max((dogs as f32).sqrt() * 0.75).max(0.5);
        while self.dogs.len() < dogs {
            let index = self.spawned;
            self.spawned += 1;
            let mut rng = Pcg32::seed_from_u64(self.settings.seed.wrapping_add(0xA076_1D64_78BD_642F) ^ index as u64);
            let mut place = centre;
            for attempt in 0..40 {
                let a = unit(&mut rng) * std::f32::consts::TAU;
                let r = radius * unit(&mut rng).sqrt();
                place = world.clamp(centre + Vec2::new(a.sin(), a.cos()) * r);
                let clear = |p: Vec2| self.dogs.iter().all(|d| horizontal(d.root_position()).distance(p) >= 1.0);
                if clear(place) || attempt == 39 {
                    break;
                }
            }
            let yaw = unit(&mut rng) * std::f32::consts::TAU;
            let mut dog = self.template.clone();
            dog.place(Vec3::new(place.x, 0.0, place.y), Vec3::new(yaw.sin(), 0.0, yaw.cos()));
            dog.set_terrain(self.terrain.clone());
            self.dogs.push(dog);
            self.steering.push(Steering::new(self.settings.seed, index));
        }
        let (i, o, k) = (self.template.input_len(), self.template.output_len(), self.template.experts());
        self.states.resize(dogs, DogState::from_world(Vec3::ZERO, Vec3::Z, 0.0));
        self.separation.resize(dogs);
        self.grid.resize(dogs);
        self.signals.resize(dogs, ControlSignal::IDLE);
        self.inputs.resize((dogs + 1) * i, 0.0);
        self.outputs.resize((dogs + 1) * o, 0.0);
        self.gating.resize((dogs + 1) * k, 0.0);
        self.batch.resize((dogs + 1) * i, 0.0);
        self.slots.resize(dogs, u32::MAX);
        self.lod.resize(dogs);
        if self.selected.is_some_and(|s| s >= dogs) {
            self.selected = None;
        }
        Ok(())
    }

    /// The world square the dogs stay in: the settings' and the terrain's.
    pub fn world(&self) -> WorldBound {
        let mut half = self.settings.world_half_extent_m.max(1.0);
        if let Some(t) = &self.terrain {
            half = half.min((t.extent_m() * 0.5 - 1.5).max(1.0));
        }
        WorldBound { half_extent_m: half }
    }

    /// One 60 Hz frame for every dog: steering, prepare, one batch
    /// evaluation, apply, then separation and the world bound. `leader` is
    /// the user's dog (followed, and kept clear of); it is not stepped here.
    /// Allocates nothing.
    pub fn step(&mut self, leader: Option<&Character>) -> CrowdReport {
        self.frame_with(leader.map_or(Leader::Absent, Leader::Stepped), &mut None)
    }

    /// As [`Crowd::step`], with the leader stepped too, in the same batch:
    /// its `control` is prepared into one more row, evaluated with the
    /// dogs' and applied after them (the dogs steer by where it was before
    /// this frame). One network call per frame for everyone, and the leader
    /// costs a row of the batch instead of a pass of its own over the
    /// weights, which for one character is bound by memory bandwidth
    /// (0.45 ms alone; about 1.5 ms next to a software rasteriser). Its
    /// motion is the same network's, summed in another order (the batch
    /// kernel), so it differs from [`Character::step`] by rounding only.
    pub fn step_with_leader(
        &mut self,
        leader: &mut Character,
        control: &ControlSignal,
    ) -> (Result<StepReport, StepRejected>, CrowdReport) {
        let mut result = None;
        let report = self.frame_with(Leader::InBatch(leader, control), &mut result);
        // `frame_with` always sets it for a leader in the batch.
        (result.unwrap_or(Err(StepRejected::Encode)), report)
    }

    /// The frame; `leader_result` receives the leader's own outcome when it
    /// is in the batch.
    fn frame_with(
        &mut self,
        mut leader: Leader<'_>,
        leader_result: &mut Option<Result<StepReport, StepRejected>>,
    ) -> CrowdReport {
        let started = Instant::now();
        let n = self.dogs.len();
        let dt = 1.0 / MANN_FPS;
        let world = self.world();
        let leader_state =
            leader.get().map(|l| DogState::from_world(l.root_position(), l.root_direction(), l.speed_mps()));
        for (state, dog) in self.states.iter_mut().zip(&self.dogs) {
            *state = DogState::from_world(dog.root_position(), dog.root_direction(), dog.speed_mps());
        }
        // Steering on the evaluator's threads too: each dog's is its own.
        self.grid.build(&self.states, &world);
        let (grid, states, behaviour) = (&self.grid, &self.states, self.settings.behaviour);
        let _ = self.evaluator.for_each_chunk_with_rows(
            &mut self.steering,
            &mut self.signals[..n],
            &|first, steering, signals| {
                for (d, (s, signal)) in steering.iter_mut().zip(signals.iter_mut()).enumerate() {
                    let me = &states[first + d];
                    *signal =
                        s.control(me, grid.around(me.position, states), leader_state.as_ref(), behaviour, &world, dt);
                }
            },
        );
        let max_stuck_s = self.steering.iter().map(Steering::stuck_s).fold(0.0f32, f32::max);
        let steered = Instant::now();

        let (il, ol, kl) = (self.template.input_len(), self.template.output_len(), self.template.experts());
        // Levels of detail: which dogs the network steps this frame.
        let lod = &self.settings.lod;
        let in_batch = usize::from(matches!(leader, Leader::InBatch(..)));
        let view = self.viewpoint.or_else(|| leader.get().map(Character::root_position)).unwrap_or(Vec3::ZERO);
        let (selected, dogs) = (self.selected, &self.dogs);
        self.lod.plan(lod, n, in_batch, |i| dogs[i].root_position().distance(view), |i| selected == Some(i));
        let mut stepped = 0;
        for (i, (dog, slot)) in dogs.iter().zip(self.slots.iter_mut()).enumerate() {
            let step = !dog.can_coast() || self.lod.steps(lod, i, self.frame);
            *slot = if step { stepped as u32 } else { u32::MAX };
            stepped += usize::from(step);
        }
        let mut per_interval = [0; MAX_LEVELS];
        for &l in &self.lod.levels {
            per_interval[l as usize] += 1;
        }

        // Prepare and apply run on the evaluator's threads: they are per-dog
        // and independent (so the result does not depend on the split), and
        // the second core would otherwise idle while the first does them.
        let (signals, slots) = (&self.signals, &self.slots);
        let _ = self.evaluator.for_each_chunk_with_rows(
            &mut self.dogs,
            &mut self.inputs[..n * il],
            &|first, dogs, rows| {
                for (d, (dog, row)) in dogs.iter_mut().zip(rows.chunks_exact_mut(il)).enumerate() {
                    if slots[first + d] != u32::MAX {
                        // A failed prepare zeroes its row; its apply reports it.
                        let _ = dog.prepare(&signals[first + d], row);
                    }
                }
            },
        );
        // The stepping dogs' rows packed, then the leader's (if in the batch).
        for (i, &slot) in self.slots.iter().enumerate() {
            if slot != u32::MAX {
                let k = slot as usize;
                self.batch[k * il..(k + 1) * il].copy_from_slice(&self.inputs[i * il..(i + 1) * il]);
            }
        }
        let rows = stepped + in_batch;
        if let Leader::InBatch(c, control) = &mut leader {
            let _ = c.prepare(control, &mut self.batch[stepped * il..rows * il]);
        }
        let prepared = Instant::now();

        let evaluated = self.evaluator.evaluate(
            &self.model,
            &self.batch[..rows * il],
            &mut self.outputs[..rows * ol],
            &mut self.gating[..rows * kl],
        );
        let network_ms = prepared.elapsed().as_secs_f32() * 1000.0;
        let per_dog_ms = network_ms / rows.max(1) as f32;
        let applying = Instant::now();

        let failed = AtomicUsize::new(0);
        let (outputs, gating, ok) = (&self.outputs, &self.gating, evaluated.is_ok());
        let error = evaluated.as_ref().err();
        self.evaluator.for_each_chunk(&mut self.dogs, &|first, dogs| {
            for (d, dog) in dogs.iter_mut().enumerate() {
                let slot = slots[first + d];
                let outcome = if slot == u32::MAX {
                    // Between its updates: carried on, not rejected.
                    dog.coast(&signals[first + d]).map(|_| ())
                } else if ok {
                    let k = slot as usize;
                    dog.set_last_network_ms(per_dog_ms);
                    dog.apply(&outputs[k * ol..(k + 1) * ol], &gating[k * kl..(k + 1) * kl]).map(|_| ())
                } else {
                    let e = error.cloned().unwrap_or(ShapeError { buffer: "crowd", expected: 0, found: 0 });
                    Err(dog.skip_network(StepRejected::Evaluate(e)))
                };
                if outcome.is_err() {
                    failed.fetch_add(1, Ordering::Relaxed);
                }
            }
        });
        if let Leader::InBatch(c, _) = &mut leader {
            *leader_result = Some(match &evaluated {
                Ok(()) => {
                    c.set_last_network_ms(per_dog_ms);
                    c.apply(&self.outputs[stepped * ol..rows * ol], &self.gating[stepped * kl..rows * kl])
                }
                Err(e) => Err(c.skip_network(StepRejected::Evaluate(e.clone()))),
            });
        }
        let rejected = failed.into_inner();
        let apply_only_ms = applying.elapsed().as_secs_f32() * 1000.0;
        self.lod.measured(network_ms, rows, apply_only_ms, n);
        let separating = Instant::now();
        let (separated_pairs, returned, min_separation_m, min_body_gap_m) =
            self.separation.keep_apart(&mut self.dogs, leader.get(), &world);
        let separation_ms = separating.elapsed().as_secs_f32() * 1000.0;
        let apply_ms = applying.elapsed().as_secs_f32() * 1000.0;
        self.frame += 1;
        CrowdReport {
            frame: self.frame,
            dogs: n,
            rejected,
            network_ms,
            steering_ms: (steered - started).as_secs_f32() * 1000.0,
            prepare_ms: (prepared - steered).as_secs_f32() * 1000.0,
            apply_ms,
            separation_ms,
            total_ms: started.elapsed().as_secs_f32() * 1000.0,
            min_separation_m,
            min_body_gap_m,
            separated_pairs,
            returned,
            max_stuck_s,
            stepped,
            per_interval,
            budget_ms: self.settings.lod.budget_ms.unwrap_or(0.0),
            budget_used_ms: network_ms + apply_only_ms,
        }
    }

    /// Where the dogs are seen from (the camera), for the levels of detail;
    /// `None`: from the leader.
    pub fn set_viewpoint(&mut self, viewpoint: Option<Vec3>) {
        self.viewpoint = viewpoint;
    }

    /// A dog that steps every frame whatever the budget (the selected one).
    pub fn set_selected(&mut self, dog: Option<usize>) {
        self.selected = dog.filter(|&d| d < self.dogs.len());
    }

    /// Threads of the network evaluation and the per-dog work from now on
    /// (1: the calling thread only); if they cannot start, the old ones stay.
    pub fn set_threads(&mut self, threads: usize) -> Result<(), ControllerError> {
        let threads = threads.max(1);
        if threads != self.settings.threads {
            self.evaluator =
                CrowdEvaluator::new(&self.model, self.capacity, threads).map_err(ControllerError::Threads)?;
            self.settings.threads = threads;
        }
        Ok(())
    }

    /// The levels of detail from now on; refused (keeping the old) if invalid.
    pub fn set_lod(&mut self, lod: LodSettings) -> Result<(), ControllerError> {
        lod.validate()?;
        self.settings.lod = lod;
        Ok(())
    }

    /// Each dog's current update interval (frames).
    pub fn update_interval(&self, dog: usize) -> u32 {
        self.lod.levels.get(dog).map_or(1, |&l| self.settings.lod.intervals[l as usize])
    }

    pub fn len(&self) -> usize {
        self.dogs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.dogs.is_empty()
    }
    pub fn dogs(&self) -> &[Character] {
        &self.dogs
    }
    /// Each dog's steering (its gait, how long it has been stuck).
    pub fn steering(&self) -> &[Steering] {
        &self.steering
    }
    /// The control signals of the last frame, one per dog.
    pub fn signals(&self) -> &[ControlSignal] {
        &self.signals
    }
    pub fn model(&self) -> &Arc<Mann> {
        &self.model
    }
    /// Frames stepped.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// Replaces the network of every dog, or fails (the model does not fit,
    /// or threads cannot start) and keeps the old one for all.
    pub fn set_model(&mut self, model: Arc<Mann>) -> Result<(), ControllerError> {
        check_model(&model)?;
        let evaluator =
            CrowdEvaluator::new(&model, self.capacity, self.settings.threads).map_err(ControllerError::Threads)?;
        // New dogs start from the new network's own settled pose.
        let template = Character::new(model.clone(), *self.template.options())?;
        for dog in &mut self.dogs {
            dog.set_model(model.clone())?;
        }
        let (i, o, k) = (template.input_len(), template.output_len(), template.experts());
        let n = self.dogs.len() + 1;
        self.inputs.resize(n * i, 0.0);
        self.outputs.resize(n * o, 0.0);
        self.gating.resize(n * k, 0.0);
        self.template = template;
        self.evaluator = evaluator;
        self.model = model;
        Ok(())
    }

    /// The ground every dog walks on (`None`: flat), as [`Character::set_terrain`].
    pub fn set_terrain(&mut self, terrain: Option<Arc<Terrain>>) {
        for dog in &mut self.dogs {
            dog.set_terrain(terrain.clone());
        }
        self.terrain = terrain;
    }
    pub fn terrain(&self) -> Option<&Arc<Terrain>> {
        self.terrain.as_ref()
    }
    pub fn settings(&self) -> &CrowdSettings {
        &self.settings
    }
    pub fn set_behaviour(&mut self, behaviour: Behaviour) {
        self.settings.behaviour = behaviour;
    }
    /// For dogs spawned from now on.
    pub fn set_spawn_radius_m(&mut self, radius_m: f32) {
        if radius_m.is_finite() {
            self.settings.spawn_radius_m = radius_m.max(0.0);
        }
    }
}

fn unit(rng: &mut Pcg32) -> f32 {
    (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}
