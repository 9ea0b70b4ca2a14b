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
use motion::skeleton::mann;

pub use crate::MAX_DOGS;

/// Roots closer than this are pushed apart after each frame (m).
pub const MIN_SEPARATION_M: f32 = 0.55;

/// Half the width of a dog's body seen from above (m): the built-in dog's
/// mesh is 0.248 m wide. [`body_gap_m`] measures with it.
pub const BODY_HALF_WIDTH_M: f32 = 0.125;

/// The separation pass keeps spines (hips to the tip of the head) this far
/// apart (m): twice the half width and a margin, so that the bodies stay
/// clear after the next frame's motion too.
const BODY_CLEARANCE_M: f32 = 2.0 * BODY_HALF_WIDTH_M + 0.02;

/// Roots farther apart than this cannot have bodies within
/// [`BODY_CLEARANCE_M`] of each other (a body reaches ≈ 0.75 m from its root).
const BODY_REACH_M: f32 = 2.0;

/// Pairs farther apart than this along x are not compared by the separation
/// pass: [`BODY_REACH_M`] and a margin for the pass's own pushes.
const SWEEP_REACH_M: f32 = BODY_REACH_M + 0.5;

/// `order` (one entry per dog) sorted by the dogs' x, ties by index, so the
/// pass's order is deterministic.
fn sort_by_x(order: &mut [u32], positions: &[Vec2]) {
    for (k, o) in order.iter_mut().enumerate() {
        *o = k as u32;
    }
    order.sort_unstable_by(|&a, &b| positions[a as usize].x.total_cmp(&positions[b as usize].x).then(a.cmp(&b)));
}

/// The spine from the hips to the tip of the head, in network joint order.
const SPINE: [usize; 6] = [mann::HIPS, mann::SPINE, mann::SPINE1, mann::NECK, mann::HEAD, mann::HEAD_SITE];

/// The gap between two dogs' bodies seen from above (m; negative: they
/// overlap), from their displayed joint positions: the horizontal distance
/// between their spines (hips to the tip of the head, as polylines) less
/// twice [`BODY_HALF_WIDTH_M`]. A measure of the output alone, independent
/// of how the separation pass pushes.
pub fn body_gap_m(a: &[Vec3], b: &[Vec3]) -> f32 {
    let spine = |j: &[Vec3]| SPINE.map(|i| horizontal(j[i]));
    spine_offset(&spine(a), &spine(b)).length() - 2.0 * BODY_HALF_WIDTH_M
}

/// The shortest vector from spine `b` to spine `a` (horizontal polylines).
fn spine_offset(a: &Spine, b: &Spine) -> Vec2 {
    let mut best = Vec2::splat(f32::INFINITY);
    for sa in a.windows(2) {
        for sb in b.windows(2) {
            let v = segment_offset(sa[0], sa[1], sb[0], sb[1]);
            if v.length_squared() < best.length_squared() {
                best = v;
            }
        }
    }
    best
}

/// A spine seen from above: [`SPINE`]'s joints, horizontal.
type Spine = [Vec2; SPINE.len()];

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
    positions: Vec<Vec2>,
    /// Dogs by root x, for the separation's sweep (kept allocated).
    by_x: Vec<u32>,
    /// Each dog's spine relative to its root (horizontal).
    bodies: Vec<Body>,
    /// Dogs the separation pass brought back inside the world this frame.
    clamped: Vec<bool>,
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
            positions: Vec::new(),
            by_x: Vec::new(),
            bodies: Vec::new(),
            clamped: Vec::new(),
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
        self.positions.resize(dogs, Vec2::ZERO);
        self.by_x.resize(dogs, 0);
        self.bodies.resize(dogs, NO_BODY);
        self.clamped.resize(dogs, false);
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
        let mut max_stuck_s = 0.0f32;
        for i in 0..n {
            let s = &mut self.steering[i];
            self.signals[i] =
                s.control(&self.states[i], &self.states, leader_state.as_ref(), self.settings.behaviour, &world, dt);
            max_stuck_s = max_stuck_s.max(s.stuck_s());
        }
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
        let (separated_pairs, returned, min_separation_m, min_body_gap_m) = self.keep_apart(leader.get(), &world);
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

    /// Pushes roots closer than [`MIN_SEPARATION_M`] apart, and bodies
    /// (hips to head tip) closer than their width (half each; all of it from
    /// the leader, which is not ours to move), and brings dogs outside the
    /// world back in. Returns the pairs pushed, the dogs returned, the
    /// smallest root distance and the smallest [`body_gap_m`] afterwards.
    fn keep_apart(&mut self, leader: Option<&Character>, world: &WorldBound) -> (usize, usize, f32, f32) {
        let n = self.dogs.len();
        for ((p, body), dog) in self.positions.iter_mut().zip(self.bodies.iter_mut()).zip(&self.dogs) {
            *p = horizontal(dog.root_position());
            *body = Body::of(dog, *p);
        }
        let leader_body = leader.map(|l| {
            let r = horizontal(l.root_position());
            (r, Body::of(l, r))
        });
        let mut pairs = 0;
        self.clamped.fill(false);
        // Relaxation passes (rarely more than a few) settle chains of crowding dogs; the world's edge
        // is applied in each, so that the last pass sees it (clamping after
        // the passes pressed dogs at the edge into each other).
        for _ in 0..16 {
            let mut moved = false;
            // Sweep and prune: dogs sorted by root x, each paired only with
            // those within reach along x (a pass moves dogs by centimetres,
            // which the margin covers), so a pass costs about n·k, not n².
            sort_by_x(&mut self.by_x, &self.positions);
            for a in 0..n {
                let i = self.by_x[a] as usize;
                if let Some((lp, lb)) = leader_body {
                    let push = separation(self.positions[i], &self.bodies[i], lp, &lb, i);
                    if push != Vec2::ZERO {
                        self.positions[i] += push;
                        pairs += 1;
                        moved = true;
                    }
                }
                for b in a + 1..n {
                    let j = self.by_x[b] as usize;
                    if self.positions[j].x - self.positions[i].x > SWEEP_REACH_M {
                        break;
                    }
                    // The lower index first, as the pair's fixed direction for coincident roots.
                    let (i, j) = (i.min(j), i.max(j));
                    let push = separation(self.positions[i], &self.bodies[i], self.positions[j], &self.bodies[j], i);
                    if push != Vec2::ZERO {
                        self.positions[i] += push * 0.5;
                        self.positions[j] -= push * 0.5;
                        pairs += 1;
                        moved = true;
                    }
                }
            }
            for (p, clamped) in self.positions.iter_mut().zip(self.clamped.iter_mut()) {
                if !world.contains(*p) {
                    *p = world.clamp(*p);
                    *clamped = true;
                    moved = true;
                }
            }
            if !moved {
                break;
            }
        }
        let returned = self.clamped.iter().filter(|&&c| c).count();
        for (p, dog) in self.positions.iter_mut().zip(self.dogs.iter_mut()) {
            let shift = *p - horizontal(dog.root_position());
            dog.translate(Vec3::new(shift.x, 0.0, shift.y));
        }
        // The measures, from the dogs as displayed (their joints, moved).
        for (body, dog) in self.bodies.iter_mut().zip(&self.dogs) {
            *body = Body::of(dog, Vec2::ZERO);
        }
        let leader = leader.map(|l| (horizontal(l.root_position()), Body::of(l, Vec2::ZERO)));
        let (mut closest, mut gap) = (f32::INFINITY, f32::INFINITY);
        let measure = |closest: &mut f32, gap: &mut f32, (ra, a): (Vec2, &Body), (rb, b): (Vec2, &Body)| {
            *closest = closest.min(ra.distance(rb));
            // A pair whose boxes are farther apart than the smallest gap so
            // far cannot have a smaller one.
            if box_distance(a, Vec2::ZERO, b, Vec2::ZERO) - 2.0 * BODY_HALF_WIDTH_M < *gap {
                *gap = gap.min(spine_offset(&a.spine, &b.spine).length() - 2.0 * BODY_HALF_WIDTH_M);
            }
        };
        let (roots, spines) = (&self.positions, &self.bodies);
        sort_by_x(&mut self.by_x, roots);
        for a in 0..n {
            let i = self.by_x[a] as usize;
            if let Some((lr, ls)) = &leader {
                measure(&mut closest, &mut gap, (roots[i], &spines[i]), (*lr, ls));
            }
            // Roots farther apart along x than the closest so far cannot be
            // closer, nor bodies (which reach less than half of BODY_REACH_M
            // from their roots) have a smaller gap than the smallest so far.
            for &j in &self.by_x[a + 1..] {
                let j = j as usize;
                if roots[j].x - roots[i].x > closest.max(gap + BODY_REACH_M) {
                    break;
                }
                measure(&mut closest, &mut gap, (roots[i], &spines[i]), (roots[j], &spines[j]));
            }
        }
        (pairs, returned, closest, gap)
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

/// The distance between the bounding boxes of two spines (0 if they overlap).
fn box_distance(a: &Body, pa: Vec2, b: &Body, pb: Vec2) -> f32 {
    ((a.lo + pa) - (b.hi + pb)).max((b.lo + pb) - (a.hi + pa)).max(Vec2::ZERO).length()
}

/// A spine and its bounding box, relative to a point (the dog's root, or
/// the world's origin).
#[derive(Debug, Clone, Copy)]
struct Body {
    spine: Spine,
    lo: Vec2,
    hi: Vec2,
}

impl Body {
    /// `dog`'s spine relative to `root`.
    fn of(dog: &Character, root: Vec2) -> Body {
        let j = dog.joint_positions();
        let spine = SPINE.map(|i| horizontal(j[i]) - root);
        let (lo, hi) = spine.iter().fold((spine[0], spine[0]), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        Body { spine, lo, hi }
    }
    fn at(&self, origin: Vec2) -> Spine {
        self.spine.map(|p| p + origin)
    }
}

const NO_BODY: Body = Body { spine: [Vec2::ZERO; SPINE.len()], lo: Vec2::ZERO, hi: Vec2::ZERO };

/// How far to move dog `a` (root `pa`, spine `ba` relative to it) away from
/// dog `b` so that their roots are [`MIN_SEPARATION_M`] and their spines
/// [`BODY_CLEARANCE_M`] apart (zero if they are); `index` picks a fixed
/// direction for coincident dogs (deterministic).
fn separation(pa: Vec2, ba: &Body, pb: Vec2, bb: &Body, index: usize) -> Vec2 {
    let away = pa - pb;
    if away.length_squared() >= BODY_REACH_M * BODY_REACH_M {
        return Vec2::ZERO;
    }
    let d = away.length();
    let fallback = if d > 1e-5 { away / d } else { Vec2::from_angle(index as f32 * 2.4) };
    let mut push = Vec2::ZERO;
    if d < MIN_SEPARATION_M - 1e-4 {
        push = fallback * (MIN_SEPARATION_M - d);
    }
    // Crossing bodies have no direction between them: they part along their
    // roots, and the push grows until the gap is there (two or three rounds).
    for _ in 0..4 {
        // Boxes this far apart hold spines at least as far apart.
        if box_distance(ba, pa + push, bb, pb) >= BODY_CLEARANCE_M {
            break;
        }
        let v = spine_offset(&ba.at(pa + push), &bb.at(pb));
        let gap = v.length();
        if gap >= BODY_CLEARANCE_M - 1e-4 {
            break;
        }
        let dir = if gap > 1e-5 { v / gap } else { fallback };
        push += dir * (BODY_CLEARANCE_M - gap);
    }
    push
}

/// The shortest vector from segment q0–q1 to segment p0–p1 (zero if they
/// cross), after Ericson, *Real-Time Collision Detection*, §5.1.9.
fn segment_offset(p0: Vec2, p1: Vec2, q0: Vec2, q1: Vec2) -> Vec2 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    const EPS: f32 = 1e-10;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let s = if denom > EPS { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let t = (b * s + f) / e;
            if t < 0.0 {
                ((-c / a).clamp(0.0, 1.0), 0.0)
            } else if t > 1.0 {
                (((b - c) / a).clamp(0.0, 1.0), 1.0)
            } else {
                (s, t)
            }
        }
    };
    (p0 + d1 * s) - (q0 + d2 * t)
}

fn horizontal(p: Vec3) -> Vec2 {
    Vec2::new(p.x, p.z)
}

fn unit(rng: &mut Pcg32) -> f32 {
    (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_offsets_are_the_shortest_vectors() {
        let v = |x: f32, y: f32| Vec2::new(x, y);
        // Parallel, side by side: 1 apart, pointing from q to p.
        assert!((segment_offset(v(0.0, 1.0), v(2.0, 1.0), v(0.0, 0.0), v(2.0, 0.0)) - v(0.0, 1.0)).length() < 1e-6);
        // Crossing: zero.
        assert!(segment_offset(v(-1.0, 0.0), v(1.0, 0.0), v(0.0, -1.0), v(0.0, 1.0)).length() < 1e-6);
        // End to end on one line, 0.5 apart.
        assert!((segment_offset(v(1.5, 0.0), v(3.0, 0.0), v(0.0, 0.0), v(1.0, 0.0)) - v(0.5, 0.0)).length() < 1e-6);
        // A T: p's end 0.3 from the middle of q.
        assert!((segment_offset(v(0.0, 0.3), v(0.0, 2.0), v(-1.0, 0.0), v(1.0, 0.0)) - v(0.0, 0.3)).length() < 1e-6);
        // Points.
        assert!((segment_offset(v(1.0, 1.0), v(1.0, 1.0), v(0.0, 0.0), v(0.0, 0.0)) - v(1.0, 1.0)).length() < 1e-6);
    }

    #[test]
    fn a_dog_nose_to_tail_behind_another_is_pushed_clear() {
        // Both face +y, roots 0.7 m apart (more than MIN_SEPARATION_M, so
        // only the bodies are too close): a's head reaches 0.15 m into b's
        // rear, along one line.
        let spine: Spine = std::array::from_fn(|i| Vec2::new(0.0, -0.05 + 0.17 * i as f32));
        let body = Body { spine, lo: spine[0], hi: spine[SPINE.len() - 1] };
        let (pa, pb) = (Vec2::ZERO, Vec2::new(0.0, 0.7));
        let push = separation(pa, &body, pb, &body, 0);
        assert!(push.y < 0.0 && push.x.abs() < 1e-6, "{push}");
        let moved = pa + push;
        let after = spine_offset(&body.at(moved), &body.at(pb)).length();
        assert!((after - BODY_CLEARANCE_M).abs() < 1e-4, "{after}");
        // Side by side just beyond the root separation: nothing to do.
        let beside = Vec2::new(MIN_SEPARATION_M + 0.01, 0.0);
        assert_eq!(separation(pa, &body, beside, &body, 0), Vec2::ZERO);
    }
}
