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
use std::time::Instant;

use glam::{Vec2, Vec3};
use mann_core::{CrowdEvaluator, Mann};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg32;
use terrain::Terrain;

use crate::character::{Character, CharacterOptions, StepRejected, check_model};
use crate::input::ControlSignal;
use crate::steering::{Behaviour, DogState, Steering, WorldBound};
use crate::{ControllerError, FPS};

/// The most dogs a crowd holds: the per-frame neighbour search is
/// quadratic, and a few thousand dogs would no longer run at 60 Hz anyway.
pub const MAX_DOGS: usize = 1024;

/// Roots closer than this are pushed apart after each frame (m).
pub const MIN_SEPARATION_M: f32 = 0.55;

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
}

impl Default for CrowdSettings {
    fn default() -> Self {
        CrowdSettings {
            behaviour: Behaviour::Follow,
            spawn_radius_m: 6.0,
            seed: 0,
            threads: 2,
            world_half_extent_m: 60.0,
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
    /// Steering, preparing the rows, and applying them with post-processing (ms).
    pub steering_ms: f32,
    pub prepare_ms: f32,
    pub apply_ms: f32,
    /// The whole frame (ms).
    pub total_ms: f32,
    /// Smallest root distance between two dogs (or a dog and the leader)
    /// after the frame (m; infinite with fewer than two).
    pub min_separation_m: f32,
    /// Root pairs that were pushed apart this frame.
    pub separated_pairs: usize,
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
    positions: Vec<Vec2>,
    signals: Vec<ControlSignal>,
    inputs: Vec<f32>,
    outputs: Vec<f32>,
    gating: Vec<f32>,
    /// Dogs ever spawned: seeds the next one's steering.
    spawned: usize,
    frame: u64,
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
        let template = Character::new(model.clone(), options)?;
        let evaluator = CrowdEvaluator::new(&model, 1, settings.threads).map_err(ControllerError::Threads)?;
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
            positions: Vec::new(),
            signals: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            gating: Vec::new(),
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
        if dogs > self.capacity {
            self.evaluator =
                CrowdEvaluator::new(&self.model, dogs, self.settings.threads).map_err(ControllerError::Threads)?;
            self.capacity = dogs;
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
        self.positions.resize(dogs, Vec2::ZERO);
        self.signals.resize(dogs, ControlSignal::IDLE);
        self.inputs.resize(dogs * i, 0.0);
        self.outputs.resize(dogs * o, 0.0);
        self.gating.resize(dogs * k, 0.0);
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
        let started = Instant::now();
        let n = self.dogs.len();
        let dt = 1.0 / FPS;
        let world = self.world();
        let leader_state = leader.map(|l| DogState::from_world(l.root_position(), l.root_direction(), l.speed_mps()));
        for (state, dog) in self.states.iter_mut().zip(&self.dogs) {
            *state = DogState::from_world(dog.root_position(), dog.root_direction(), dog.speed_mps());
        }
        let mut max_stuck_s = 0.0f32;
        for i in 0..n {
            let s = &mut self.steering[i];
            self.signals[i] =
                s.control(&self.states[i], &self.states, leader_state.as_ref(), self.settings.behaviour, &world, dt);
            max_stuck_s = max_stuck_s.max(s.stuck_s());
        }
        let steered = Instant::now();

        let (il, ol, kl) = (self.template.input_len(), self.template.output_len(), self.template.experts());
        // Prepare and apply run on the evaluator's threads: they are per-dog
        // and independent (so the result does not depend on the split), and
        // the second core would otherwise idle while the first does them.
        let signals = &self.signals;
        let _ = self.evaluator.for_each_chunk_with_rows(&mut self.dogs, &mut self.inputs, &|first, dogs, rows| {
            for ((dog, signal), row) in dogs.iter_mut().zip(&signals[first..]).zip(rows.chunks_exact_mut(il)) {
                // A failed prepare zeroes its row; its apply reports it.
                let _ = dog.prepare(signal, row);
            }
        });
        let prepared = Instant::now();

        let evaluated = self.evaluator.evaluate(&self.model, &self.inputs, &mut self.outputs, &mut self.gating);
        let network_ms = prepared.elapsed().as_secs_f32() * 1000.0;
        let per_dog_ms = network_ms / n.max(1) as f32;
        let applying = Instant::now();

        let rejected = match evaluated {
            Ok(()) => {
                let failed = AtomicUsize::new(0);
                let (outputs, gating) = (&self.outputs, &self.gating);
                self.evaluator.for_each_chunk(&mut self.dogs, &|first, dogs| {
                    let rows = outputs[first * ol..].chunks_exact(ol).zip(gating[first * kl..].chunks_exact(kl));
                    for (dog, (output, gating)) in dogs.iter_mut().zip(rows) {
                        dog.set_last_network_ms(per_dog_ms);
                        if dog.apply(output, gating).is_err() {
                            failed.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                });
                failed.into_inner()
            }
            Err(e) => {
                for dog in &mut self.dogs {
                    dog.skip_network(StepRejected::Evaluate(e.clone()));
                }
                n
            }
        };
        let (separated_pairs, returned, min_separation_m) = self.keep_apart(leader_state.as_ref(), &world);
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
            total_ms: started.elapsed().as_secs_f32() * 1000.0,
            min_separation_m,
            separated_pairs,
            returned,
            max_stuck_s,
        }
    }

    /// Pushes roots closer than [`MIN_SEPARATION_M`] apart (half each; all
    /// of it from the leader, which is not ours to move) and brings dogs
    /// outside the world back in. Returns the pairs pushed, the dogs
    /// returned and the smallest distance afterwards.
    fn keep_apart(&mut self, leader: Option<&DogState>, world: &WorldBound) -> (usize, usize, f32) {
        let n = self.dogs.len();
        for (p, dog) in self.positions.iter_mut().zip(&self.dogs) {
            *p = horizontal(dog.root_position());
        }
        let mut pairs = 0;
        let min = MIN_SEPARATION_M;
        // A few relaxation passes settle chains of overlapping dogs.
        for _ in 0..3 {
            let mut moved = false;
            for i in 0..n {
                if let Some(l) = leader {
                    let away = self.positions[i] - l.position;
                    let d = away.length();
                    if d < min - 1e-4 {
                        let dir = if d > 1e-5 { away / d } else { Vec2::X };
                        self.positions[i] += dir * (min - d);
                        pairs += 1;
                        moved = true;
                    }
                }
                for j in i + 1..n {
                    let away = self.positions[i] - self.positions[j];
                    let d = away.length();
                    if d < min - 1e-4 {
                        // Coincident dogs part along a fixed, index-dependent direction (deterministic).
                        let dir = if d > 1e-5 { away / d } else { Vec2::from_angle(i as f32 * 2.4) };
                        let half = dir * ((min - d) * 0.5);
                        self.positions[i] += half;
                        self.positions[j] -= half;
                        pairs += 1;
                        moved = true;
                    }
                }
            }
            if !moved {
                break;
            }
        }
        let mut returned = 0;
        for (p, dog) in self.positions.iter_mut().zip(self.dogs.iter_mut()) {
            if !world.contains(*p) {
                *p = world.clamp(*p);
                returned += 1;
            }
            let shift = *p - horizontal(dog.root_position());
            dog.translate(Vec3::new(shift.x, 0.0, shift.y));
        }
        let mut closest = f32::INFINITY;
        for i in 0..n {
            if let Some(l) = leader {
                closest = closest.min(self.positions[i].distance(l.position));
            }
            for j in i + 1..n {
                closest = closest.min(self.positions[i].distance(self.positions[j]));
            }
        }
        (pairs, returned, closest)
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
        let n = self.dogs.len();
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

fn horizontal(p: Vec3) -> Vec2 {
    Vec2::new(p.x, p.z)
}

fn unit(rng: &mut Pcg32) -> f32 {
    (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}
