//! The fixed-step clock: real time owed → whole 60 Hz steps, within a
//! catch-up limit and a wall-time budget, and what one step does (the
//! control signal, the user's dog with the crowd, the rings and the recorder).

use controller::ControlSignal;
use glam::Mat4;
use motion::Action;

use super::crowd::watched_in;
use super::{InputSource, PLANTED_HEIGHT_M, STEP_S, Sim};
use crate::platform::Instant;

/// A frame catches up on at most this much simulated time, however slowly
/// the window draws (a software renderer at 4 fps owes 0.25 s a frame, and
/// a network step costs well under 1 ms, so the dog still keeps real time).
/// Only a longer stall (a dragged window, a debugger) is dropped, and
/// counted in [`Sim::dropped_s`], so the Network panel can show it. In
/// the web page 0.5 s: a browser drawing WebGL2 in software (SwiftShader)
/// gives 4–5 frames a second whose gaps pass 0.25 s now and then.
pub const MAX_CATCH_UP_S: f64 = if cfg!(target_family = "wasm") { 0.5 } else { 0.25 };
pub(super) const MAX_STEPS_PER_FRAME: u32 = (MAX_CATCH_UP_S * motion::MANN_FPS as f64) as u32;
/// Wall time a frame may spend stepping (s). When the steps cost more than
/// the time they simulate (a large crowd on a slow machine) the simulation
/// cannot keep real time anyway; stopping here keeps the window responsive
/// (the rest is dropped and counted) instead of every frame running all 15.
pub const STEP_BUDGET_S: f64 = MAX_CATCH_UP_S;
/// Slow motion runs the simulation at this fraction of real time.
const SLOW_MOTION: f64 = 0.25;

impl Sim {
    /// Simulated time over the time the wall clock asked for (1 when nothing
    /// was dropped; slow motion asks for a quarter, so it stays 1 there too).
    pub fn real_time_factor(&self) -> f64 {
        if self.owed_s > 0.0 { (self.owed_s - self.dropped_s) / self.owed_s } else { 1.0 }
    }

    /// Advances by `dt_s` of real time: as many fixed steps as are due.
    /// Returns the number of steps taken.
    pub fn advance(&mut self, dt_s: f64) -> u32 {
        if self.paused {
            self.accumulator_s = 0.0;
            return 0;
        }
        let owed = dt_s * if self.slow_motion { SLOW_MOTION } else { 1.0 };
        self.owed_s += owed;
        self.accumulator_s += owed;
        let mut steps = 0;
        let started = Instant::now();
        while self.accumulator_s >= STEP_S {
            // At least one step a frame, whatever the budget.
            let spent = steps > 0 && started.elapsed().as_secs_f64() > self.step_budget_s;
            if steps == MAX_STEPS_PER_FRAME || spent {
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
        // A frame the controller rejects keeps the last pose; the next one
        // tries again. With a crowd, the user's dog rides in its batch: one
        // network call a frame for all, and a row instead of a whole pass
        // over the weights for the user's dog.
        if self.crowd.is_empty() {
            let _ = self.character.step(&signal);
        } else {
            let (_, report) = self.crowd.step_with_leader(&mut self.character, &signal);
            self.crowd_report = report;
        }
        self.last_signal = signal;
        self.source = source;
        self.time_s += STEP_S;
        self.steps += 1;
        let planted = self.planted_paws();
        let watched = watched_in(&self.character, &self.crowd, self.selection);
        self.history.push(self.time_s, watched.gating_weights(), watched.phase());
        self.footfalls.push(self.time_s, watched.contacts(), planted);
        let world: &[Mat4] = self.character.joint_world_matrices();
        self.recorder.push(world, &signal);
    }

    /// Which displayed paw sites of the watched dog touch the ground (the terrain, if any).
    fn planted_paws(&self) -> [bool; 4] {
        let c = self.watched();
        let positions = c.joint_positions();
        self.paws.map(|paw| {
            paw.is_some_and(|j| {
                let p = positions[j];
                let ground = c.terrain().map_or(0.0, |t| t.height(p.x, p.z));
                p.y - ground < PLANTED_HEIGHT_M
            })
        })
    }

    fn control(&self) -> (ControlSignal, InputSource) {
        if let Some((_, script)) = &self.script
            && (self.time_s as f32) < script.duration_s()
        {
            return (script.signal_at(self.time_s as f32), InputSource::Script);
        }
        // A connected pad at rest leaves the keyboard in charge.
        if let Some(s) = self.pad
            && s != ControlSignal::IDLE
        {
            return (s, InputSource::Gamepad);
        }
        (self.keyboard.signal(), InputSource::Keyboard)
    }
}
