//! The rings the views read: the last seconds of gating weights (the
//! Experts plot) and of paw contacts (the Footfall view).

use super::STEP_S;

/// Seconds of gating weights the Experts plot shows.
pub const HISTORY_S: f64 = 10.0;
/// Seconds of paw contacts the Footfall view keeps.
pub const FOOTFALL_S: f64 = 5.0;

/// Ring buffer of the last [`HISTORY_S`] seconds of gating weights (a
/// PFNN's: its 4 control-point coefficients, and its phase).
pub struct GatingHistory {
    pub experts: usize,
    /// Whether the model is a PFNN (the phase is kept too).
    pub pfnn: bool,
    capacity: usize,
    /// `capacity × experts`, oldest first starting at `start`.
    weights: Vec<f32>,
    /// A PFNN's phase per sample (empty for a MANN).
    phases: Vec<f32>,
    times_s: Vec<f64>,
    start: usize,
    len: usize,
}

impl GatingHistory {
    pub fn new(experts: usize, pfnn: bool) -> GatingHistory {
        let capacity = (HISTORY_S / STEP_S).round() as usize;
        GatingHistory {
            experts,
            pfnn,
            capacity,
            weights: vec![0.0; capacity * experts],
            phases: vec![0.0; if pfnn { capacity } else { 0 }],
            times_s: vec![0.0; capacity],
            start: 0,
            len: 0,
        }
    }

    pub fn clear(&mut self) {
        self.start = 0;
        self.len = 0;
    }

    /// One step's weights, and a PFNN's phase (ignored for a MANN).
    pub fn push(&mut self, t_s: f64, gating: &[f32], phase: Option<f32>) {
        let slot = crate::record::ring_push(&mut self.start, &mut self.len, self.capacity);
        let k = self.experts;
        let n = gating.len().min(k);
        self.weights[slot * k..slot * k + n].copy_from_slice(&gating[..n]);
        self.times_s[slot] = t_s;
        if let Some(p) = self.phases.get_mut(slot) {
            *p = phase.unwrap_or(0.0);
        }
    }

    /// A PFNN's phase at the `i`-th oldest sample (`None` for a MANN).
    pub fn phase(&self, i: usize) -> Option<f32> {
        self.phases.get((self.start + i) % self.capacity).copied()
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

/// Ring buffer of the last [`FOOTFALL_S`] seconds of paw contacts, one
/// byte per step: bit `p` the controller's contact of paw `p` (its order:
/// left fore, right fore, left hind, right hind), bit `4 + p` the displayed
/// paw site within [`PLANTED_HEIGHT_M`](super::PLANTED_HEIGHT_M) of the ground.
pub struct FootfallHistory {
    capacity: usize,
    masks: Vec<u8>,
    times_s: Vec<f64>,
    start: usize,
    len: usize,
}

impl FootfallHistory {
    pub fn new() -> FootfallHistory {
        let capacity = (FOOTFALL_S / STEP_S).round() as usize;
        FootfallHistory { capacity, masks: vec![0; capacity], times_s: vec![0.0; capacity], start: 0, len: 0 }
    }

    pub fn clear(&mut self) {
        self.start = 0;
        self.len = 0;
    }

    pub fn push(&mut self, t_s: f64, contacts: [bool; 4], planted: [bool; 4]) {
        let slot = crate::record::ring_push(&mut self.start, &mut self.len, self.capacity);
        let mut mask = 0;
        for p in 0..4 {
            mask |= u8::from(contacts[p]) << p | u8::from(planted[p]) << (4 + p);
        }
        self.masks[slot] = mask;
        self.times_s[slot] = t_s;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// The `i`-th oldest sample: time and contact mask.
    pub fn get(&self, i: usize) -> (f64, u8) {
        let slot = (self.start + i) % self.capacity;
        (self.times_s[slot], self.masks[slot])
    }
}
