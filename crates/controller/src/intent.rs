//! The intent: the control signal steers the trajectory (the original's
//! `PredictTrajectory`). Each frame the request becomes an [`Intent`] (a
//! desired velocity, turn and action styles, from the control signal, the
//! current motion and a speed PID); the [`Targets`] ease toward it, and the
//! future trajectory points and their action weights blend toward the
//! targets. The network never runs here.

use glam::{Vec2, Vec3};
use motion::features::SAMPLE_STEP;
use motion::{Action, ActionWeights, MANN_FPS, RootFrame};

use crate::constants::*;
use crate::input::ControlSignal;
use crate::trajectory::{FUTURE_POINTS, POINTS, ROOT_POINT, TrajectoryPoint, horizontal, lerp, lerp3, turn_right};

/// What the trajectory is steered toward, eased frame by frame, and the
/// speed PID: the state the intent carries between frames.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Targets {
    pub direction: Vec3,
    pub velocity: Vec3,
    /// The heading to keep while there is no turn input (captured when turning stops).
    pub held_heading: Option<Vec3>,
    /// How far the future follows the network's predicted trajectory (0..1).
    pub correction: f32,
    pid: Pid,
    /// Whether the last frame steered (moved, turned or ran up to a jump).
    steering: bool,
    /// Whether a jump was granted and is still requested.
    jumping: bool,
}

impl Default for Targets {
    /// Standing, facing +z.
    fn default() -> Self {
        Targets {
            direction: Vec3::Z,
            velocity: Vec3::ZERO,
            held_heading: None,
            correction: 1.0,
            pid: Pid::default(),
            steering: false,
            jumping: false,
        }
    }
}

impl Targets {
    /// Turns (and moves) the targets' vectors with the dog: `vector` maps a world direction.
    pub(crate) fn map_vectors(&mut self, vector: impl Fn(Vec3) -> Vec3) {
        self.direction = vector(self.direction);
        self.held_heading = self.held_heading.map(&vector);
        self.velocity = vector(self.velocity);
    }

    /// The original's `PredictTrajectory`: the request becomes targets, and
    /// the future trajectory and its action weights blend toward them.
    pub(crate) fn predict(&mut self, points: &mut [TrajectoryPoint; POINTS], control: &ControlSignal) {
        let intent = self.intent(points, control);
        self.ease(points, &intent);
        self.blend_future(points);
        self.blend_future_actions(points, &intent.styles, intent.gain);
    }

    /// What the dog should do this frame: the desired velocity, turn and
    /// action styles, from the control signal, the current motion and the
    /// speed PID.
    fn intent(&mut self, points: &[TrajectoryPoint; POINTS], control: &ControlSignal) -> Intent {
        let current = points[ROOT_POINT];
        let speed = current.velocity.length();
        let deflection = if control.move_dir.is_finite() { control.move_dir.length().min(1.0) } else { 0.0 };
        let mut turn = if control.turn.is_finite() { control.turn.clamp(-1.0, 1.0) } else { 0.0 };
        let requested = control.requested_action();
        let moving = deflection > 0.0 || turn != 0.0;
        let mut styles = requested_styles(moving, requested);
        // A jump request steers too (it needs a run-up); sit/stand/lie only decay.
        let steering = moving || requested == Some(Action::Jump);
        let gain = if steering { TARGET_GAIN } else { TARGET_DECAY };
        // A jump asked of a standing dog starts the speed PID afresh: the
        // integral wound up while it slowed to a stop held the run-up back
        // (after a canter stop, stalled at 0.4 m/s for 2 s). Only then: other
        // starts keep the original's PID, and their measured speeds.
        if steering && !self.steering && requested == Some(Action::Jump) {
            self.pid.reset();
        }
        self.steering = steering;

        let curvature = curvature(points);
        let jump_speed = control.gait.speed_mps().max(JUMP_RUN_SPEED_MPS);
        // A jump's run-up aims for the jump's speed from its first frame.
        let move_speed = if requested == Some(Action::Jump) {
            jump_speed
        } else {
            control.gait.speed_mps() * if deflection > 0.0 { deflection } else { 1.0 }
        };
        let speed_bias = self.speed_bias(move_speed, jump_speed, turn, &current.actions, speed, curvature);
        let mut local_velocity = desired_local_velocity(control.move_dir, speed_bias, turn, speed);
        if styles[Action::Jump] == 0.0 {
            styles[Action::Move] = styles[Action::Move].max(speed.clamp(0.0, 1.0).powi(2));
            if styles[Action::Move] > 0.0 {
                local_velocity.z = local_velocity.z.max(MIN_FORWARD * styles[Action::Move]);
            }
        } else {
            // A jump runs straight ahead; until it is granted, the dog runs up to it.
            local_velocity = Vec3::new(0.0, 0.0, speed_bias);
            turn = 0.0;
            // Granted, it holds while requested: the jump's own predicted
            // path bends past the curvature limit, which withdrew and
            // regranted it every few frames.
            let jump_now = self.jumping || (curvature <= JUMP_MAX_CURVATURE && speed >= JUMP_MIN_SPEED_MPS);
            self.jumping = jump_now;
            styles = ActionWeights::default();
            styles[if jump_now { Action::Jump } else { Action::Move }] = 1.0;
        }
        if requested != Some(Action::Jump) {
            self.jumping = false;
        }
        if (styles[Action::Sit] > 0.0 || styles[Action::Stand] > 0.0 || styles[Action::Lie] > 0.0)
            && speed > STATIC_ACTION_MAX_SPEED_MPS
        {
            styles[Action::Sit] = 0.0;
            styles[Action::Stand] = 0.0;
            styles[Action::Lie] = 0.0;
        }
        Intent { local_velocity, turn, styles, gain }
    }

    /// The speed the desired velocity aims for: the current action mix
    /// weighted by each action's speed (`move_speed`: the gait's, or a
    /// requested jump's during its run-up; the original's `PoolBias`), plus the
    /// PID on the speed error while not turning.
    fn speed_bias(
        &mut self,
        move_speed: f32,
        jump_speed: f32,
        turn: f32,
        actions: &ActionWeights,
        speed: f32,
        curvature: f32,
    ) -> f32 {
        let mix_speed = actions[Action::Move] * move_speed + actions[Action::Jump] * jump_speed;
        let mut speed_bias = mix_speed;
        if turn == 0.0 {
            speed_bias += self.pid.update(lerp(mix_speed, speed, curvature), speed, 1.0 / MANN_FPS);
        } else {
            self.pid.reset();
        }
        speed_bias
    }

    /// Eases the target direction, target velocity and trajectory
    /// correction toward the intent.
    fn ease(&mut self, points: &[TrajectoryPoint; POINTS], intent: &Intent) {
        let heading = points[ROOT_POINT].direction;
        // Without turn input the heading is held where turning stopped: the
        // original followed the current heading, which lets the network's
        // small yaw bias drift the dog off a straight line.
        let goal_direction = if intent.turn != 0.0 {
            self.held_heading = None;
            turn_right(heading, intent.turn * TURN_DEG)
        } else {
            *self.held_heading.get_or_insert(heading)
        };
        let eased_direction = lerp3(self.direction, goal_direction, intent.gain);
        self.direction = horizontal(eased_direction).try_normalize().unwrap_or(heading);
        let target_frame = RootFrame { position: Vec3::ZERO, forward: self.direction };
        let goal_velocity = target_frame.vector_from_local(intent.local_velocity);
        self.velocity = lerp3(self.velocity, goal_velocity, intent.gain);
        // |move.normalized| as in Unity, which treats lengths below 1e-5 as zero.
        let moving_intent = if intent.local_velocity.length() > 1e-5 { 1.0 } else { 0.0 };
        let goal_correction = f32::max(moving_intent, intent.turn.abs());
        self.correction = lerp(self.correction, goal_correction, intent.gain);
    }

    /// Future points: blended toward the targets, more so further ahead.
    fn blend_future(&self, points: &mut [TrajectoryPoint; POINTS]) {
        let dt = 1.0 / MANN_FPS;
        let mut previous_old = points[ROOT_POINT].position;
        let mut previous_new = previous_old;
        let blends = &*FUTURE_BLENDS;
        for (i, p) in points.iter_mut().enumerate().skip(ROOT_POINT + 1) {
            let [position_blend, direction_blend, velocity_blend] = blends[i - ROOT_POINT - 1];
            let old = p.position;
            // One point per 60 Hz frame (the original used 1/50 here, which
            // stretched the future by 20 % against its 60 Hz training data).
            let step = lerp3(old - previous_old, self.velocity * dt, position_blend);
            previous_old = old;
            previous_new += step;
            p.position = previous_new;
            p.direction =
                horizontal(lerp3(p.direction, self.direction, direction_blend)).try_normalize().unwrap_or(p.direction);
            p.velocity = lerp3(p.velocity, self.velocity, velocity_blend);
        }
    }

    /// Action weights move toward the requested styles, at once at the last
    /// point and by `ACTION_TRANSITION` per frame at the current one; the
    /// desired speeds follow the target speed.
    fn blend_future_actions(&self, points: &mut [TrajectoryPoint; POINTS], styles: &ActionWeights, gain: f32) {
        let target_speed = self.velocity.length();
        for (i, p) in points.iter_mut().enumerate().skip(ROOT_POINT) {
            let rate = ACTION_TRANSITION + (1.0 - ACTION_TRANSITION) * future_weight(i);
            for (weight, style) in p.actions.iter_mut().zip(styles.iter()) {
                *weight = lerp(*weight, *style, rate);
            }
            p.actions.normalise();
            p.speed = lerp(p.speed, target_speed, gain);
        }
    }
}

/// How much the trajectory turns: 0 straight … 1 half a turn or more.
fn curvature(points: &[TrajectoryPoint; POINTS]) -> f32 {
    // Summed signed turning angle of the 10-frame polyline, half a turn = 1 (the original's GetCurvature).
    let mut sum = 0.0f32;
    let mut i = SAMPLE_STEP;
    while i + SAMPLE_STEP < POINTS {
        let a = horizontal(points[i].position - points[i - SAMPLE_STEP].position);
        let b = horizontal(points[i + SAMPLE_STEP].position - points[i].position);
        if a.length_squared() > 1e-10 && b.length_squared() > 1e-10 {
            sum += a.cross(b).y.atan2(a.dot(b)).to_degrees();
        }
        i += SAMPLE_STEP;
    }
    (sum.abs() / 180.0).clamp(0.0, 1.0)
}

/// The original's PID controller on speed.
#[derive(Debug, Clone, Copy, Default)]
struct Pid {
    integrator: f32,
    last_error: f32,
}

impl Pid {
    fn update(&mut self, target: f32, current: f32, dt: f32) -> f32 {
        let [p, i, d] = PID_GAINS;
        let error = target - current;
        self.integrator += error * dt;
        let diff = (error - self.last_error) / dt;
        self.last_error = error;
        error * p + self.integrator * i + diff * d
    }
    fn reset(&mut self) {
        *self = Pid::default();
    }
}

/// What the dog should do in one frame, before easing.
struct Intent {
    /// Desired velocity in the dog's frame (x right, z forward), m/s.
    local_velocity: Vec3,
    /// Turn input in [−1, 1] (0 while a jump runs straight).
    turn: f32,
    /// The action weights the future blends toward (one-hot per request).
    styles: ActionWeights,
    /// How fast the targets follow: `TARGET_GAIN` while steering, else `TARGET_DECAY`.
    gain: f32,
}

/// The request as one-hot action styles (several may be on, as with the
/// original's keys); idle only when nothing is asked.
fn requested_styles(moving: bool, requested: Option<Action>) -> ActionWeights {
    let mut styles = ActionWeights::default();
    styles[Action::Move] = if moving { 1.0 } else { 0.0 };
    if let Some(a) = requested {
        styles[a.index()] = 1.0;
    }
    if !moving && requested.is_none() {
        styles[Action::Idle] = 1.0;
    }
    styles
}

/// Desired velocity in the dog's frame (x right, z forward): the stick
/// direction at the speed bias; turning without moving walks a tight
/// circle, sideways requests bend forward with speed.
fn desired_local_velocity(move_dir: Vec2, speed_bias: f32, turn: f32, speed: f32) -> Vec3 {
    let direction = if move_dir.is_finite() { Vec3::new(move_dir.x, 0.0, move_dir.y) } else { Vec3::ZERO };
    let velocity = speed_bias * direction.normalize_or_zero();
    if velocity.length_squared() == 0.0 && turn != 0.0 {
        TURN_IN_PLACE_SPEED_MPS * Vec3::Z
    } else if velocity.z == 0.0 && turn != 0.0 {
        speed_bias * Vec3::new(velocity.x, 0.0, 1.0).normalize()
    } else {
        lerp3(velocity, speed_bias * Vec3::Z, speed / FORWARD_BLEND_SPEED_MPS)
    }
}

/// How far ahead trajectory point `i` is: 0 at the current point, 1 at the last.
fn future_weight(i: usize) -> f32 {
    (i - ROOT_POINT) as f32 / FUTURE_POINTS as f32
}

/// Blend toward the targets at future weight `ahead`: 1 − (1 − ahead)^bias.
fn future_blend(ahead: f32, bias: f32) -> f32 {
    1.0 - (1.0 - ahead).powf(bias)
}

/// Each future point's position, direction and velocity blends: the same
/// every frame for every dog, so worked out once (150 `powf` a dog a frame
/// otherwise).
static FUTURE_BLENDS: std::sync::LazyLock<[[f32; 3]; FUTURE_POINTS]> = std::sync::LazyLock::new(|| {
    std::array::from_fn(|k| {
        let ahead = future_weight(ROOT_POINT + 1 + k);
        [BLEND_BIAS_POSITION, BLEND_BIAS_DIRECTION, BLEND_BIAS_VELOCITY].map(|bias| future_blend(ahead, bias))
    })
});
