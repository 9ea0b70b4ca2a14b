//! One character's step on several threads.
//!
//! One character is bound by memory bandwidth: a step reads every expert
//! weight once (22 MB for the paper's network), and one core cannot pull
//! as many bytes per second as the machine's memory system delivers to
//! all of them. So each expert layer's stacked matrix is cut into bands of
//! weight panels, then the gated blend of the layer's outputs into bands of
//! rows; the threads claim bands from a counter until none is left, and
//! the next phase starts when every band of this one is done (the next
//! layer reads the whole of this one's output). The gating network (a few
//! thousand multiply-adds) and the normalisations stay on the calling
//! thread.
//!
//! Claiming, not fixed shares: on a machine whose other cores are busy
//! (the app's software renderer), a helper thread that is not running just
//! leaves its bands to the caller, and [`HelperPool`] lets the caller start
//! without waiting for helpers to wake.
//!
//! The result is bit for bit the one-thread step's: every output row is
//! computed by the same kernel with the same operations in the same order
//! (bands of whole panels; blend bands start on multiples of 8 rows, so the
//! vector blend and its scalar tail cover the same rows as in one call).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::kernels::{CHUNK, PANEL, round_up};
use crate::network::ExpertLayer;
use crate::{Kernel, Mann, Scratch};

/// Weight panels per claimed band: about 64 KB of f32 weights at 480–512
/// columns, so a layer has a few dozen bands.
const PANELS_PER_BAND: usize = 32;
/// Output rows per claimed blend band (a multiple of 8).
const ROWS_PER_BAND: usize = 128;
/// Phases of a step: multiply and blend for each of the three layers.
const PHASES: usize = 6;

/// The claim and completion counters of one step's phases.
pub(crate) struct Phases {
    claimed: [AtomicUsize; PHASES],
    done: [AtomicUsize; PHASES],
}

impl Phases {
    pub(crate) fn new() -> Self {
        Self { claimed: Default::default(), done: Default::default() }
    }
    /// Before a step, with no thread working.
    fn reset(&self) {
        for (c, d) in self.claimed.iter().zip(&self.done) {
            c.store(0, Ordering::Relaxed);
            d.store(0, Ordering::Relaxed);
        }
    }
    /// Runs `work(i)` for every band `i < bands` of `phase` that this thread
    /// claims, then waits until all of the phase's bands are done.
    fn run(&self, phase: usize, bands: usize, work: impl Fn(usize)) {
        loop {
            let i = self.claimed[phase].fetch_add(1, Ordering::Relaxed);
            if i >= bands {
                break;
            }
            work(i);
            self.done[phase].fetch_add(1, Ordering::Release);
        }
        let mut spins = 0u32;
        while self.done[phase].load(Ordering::Acquire) < bands {
            spin(&mut spins);
        }
    }
}

/// Spins for a while, then yields the core (a machine whose cores are busy).
fn spin(spins: &mut u32) {
    if *spins < 1 << 12 {
        std::hint::spin_loop();
        *spins += 1;
    } else {
        std::thread::yield_now();
    }
}

type Task = dyn Fn(usize) + Sync;

/// Runs a task on the threads it lends, calling it with each thread's index
/// (the caller's, 0, first): [`HelperPool::run`] or the crowd's pool.
pub(crate) type Runner<'a> = dyn Fn(&(dyn Fn(usize) + Sync)) + 'a;

/// A lifetime-erased pointer to the current task (see [`HelperPool::run`]).
#[derive(Clone, Copy)]
struct TaskPtr(*const Task);
// SAFETY: the pointee is `Sync`, and used only while `run` keeps it borrowed.
unsafe impl Send for TaskPtr {}

/// A helper's state for the current task: helpers join a task only while
/// it is open, and the caller closes it when its own work is done.
const IDLE: usize = 0;
const OPEN: usize = 1;
const JOINED: usize = 2;
const FINISHED: usize = 3;

struct HelperShared {
    task: Mutex<Option<TaskPtr>>,
    /// Helpers that have started (a thread's start allocates; see `new`).
    ready: AtomicUsize,
    states: Vec<AtomicUsize>,
    stop: AtomicBool,
    panicked: AtomicBool,
}

/// Threads that help the caller with a task when they are free to, without
/// the caller waiting for them to wake: [`HelperPool::run`] runs the task on
/// the calling thread at once, and on each helper that starts before the
/// caller has finished its part. (The crowd's [`crate::pool::StepPool`]
/// instead runs every thread's fixed share in lock-step.)
pub(crate) struct HelperPool {
    shared: Arc<HelperShared>,
    workers: Vec<JoinHandle<()>>,
}

impl HelperPool {
    /// `threads` in all, counting the calling thread.
    pub(crate) fn new(threads: usize) -> std::io::Result<Self> {
        let helpers = crate::pool::os_threads(threads) - 1;
        let shared = Arc::new(HelperShared {
            task: Mutex::new(None),
            ready: AtomicUsize::new(0),
            states: (0..helpers).map(|_| AtomicUsize::new(IDLE)).collect(),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
        });
        let mut pool = Self { shared, workers: Vec::with_capacity(helpers) };
        for h in 0..helpers {
            let shared = Arc::clone(&pool.shared);
            // On failure, `pool` drops and stops the helpers already started.
            let handle =
                std::thread::Builder::new().name(format!("mann-step-{}", h + 1)).spawn(move || helper(&shared, h))?;
            pool.workers.push(handle);
        }
        // Wait for every helper to run: a thread's start allocates (its
        // name, its stack guard), which must happen here and not during a
        // step.
        let mut spins = 0u32;
        while pool.shared.ready.load(Ordering::Acquire) < helpers {
            spin(&mut spins);
        }
        Ok(pool)
    }

    pub(crate) fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Runs `f(0)` on the calling thread and `f(h + 1)` on each helper `h`
    /// that joins in time; returns when the caller and every helper that
    /// joined have finished. `f` must do all the work whichever threads
    /// join (claiming it, as [`Phases`] does).
    pub(crate) fn run(&self, f: &(dyn Fn(usize) + Sync + '_)) {
        let s = &self.shared;
        if !self.workers.is_empty() {
            // SAFETY: only the lifetime is erased; a helper dereferences the
            // pointer only after joining (OPEN → JOINED), and this call
            // returns only after every helper is closed out or FINISHED.
            let ptr: *const Task = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync + '_), &'static Task>(f) };
            *s.task.lock().unwrap_or_else(|e| e.into_inner()) = Some(TaskPtr(ptr));
            for state in &s.states {
                state.store(OPEN, Ordering::Release);
            }
            for w in &self.workers {
                w.thread().unpark();
            }
        }
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(0)));
        for state in &s.states {
            // A helper that has not joined yet never will for this task.
            if state.compare_exchange(OPEN, IDLE, Ordering::AcqRel, Ordering::Acquire).is_err() {
                let mut spins = 0u32;
                while state.load(Ordering::Acquire) != FINISHED {
                    spin(&mut spins);
                }
                state.store(IDLE, Ordering::Relaxed);
            }
        }
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if s.panicked.swap(false, Ordering::AcqRel) {
            panic!("a network step helper thread panicked");
        }
    }
}

impl Drop for HelperPool {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        for w in self.workers.drain(..) {
            w.thread().unpark();
            let _ = w.join();
        }
    }
}

fn helper(s: &HelperShared, h: usize) {
    s.ready.fetch_add(1, Ordering::Release);
    let state = &s.states[h];
    loop {
        // Spin a little after each task (steps come in quick succession in
        // a benchmark), then sleep until the next one opens.
        let mut spins = 0u32;
        while state.load(Ordering::Acquire) != OPEN {
            if s.stop.load(Ordering::Acquire) {
                return;
            }
            if spins < 1 << 14 {
                std::hint::spin_loop();
                spins += 1;
            } else {
                std::thread::park();
            }
        }
        if state.compare_exchange(OPEN, JOINED, Ordering::AcqRel, Ordering::Acquire).is_err() {
            continue;
        }
        let task = *s.task.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(TaskPtr(f)) = task {
            // SAFETY: joined, so `run` keeps the task borrowed until FINISHED.
            let f = unsafe { &*f };
            if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(h + 1))).is_err() {
                s.panicked.store(true, Ordering::Release);
            }
        }
        state.store(FINISHED, Ordering::Release);
    }
}

/// Buffers written by several threads, each its own disjoint band in a
/// phase, and read whole only in a later phase.
#[derive(Clone, Copy)]
struct Shared(*mut f32);
// SAFETY: see `forward_split`: bands are disjoint, phases ordered by `Phases`.
unsafe impl Send for Shared {}
// SAFETY: as for `Send`.
unsafe impl Sync for Shared {}

impl Shared {
    /// # Safety
    /// `lo..hi` lies in the buffer and no other thread touches it in this phase.
    unsafe fn band<'a>(self, lo: usize, hi: usize) -> &'a mut [f32] {
        // SAFETY: as the caller promises.
        unsafe { std::slice::from_raw_parts_mut(self.0.add(lo), hi - lo) }
    }
    /// # Safety
    /// `0..len` lies in the buffer and no thread writes it in this phase.
    unsafe fn whole<'a>(self, len: usize) -> &'a [f32] {
        // SAFETY: as the caller promises.
        unsafe { std::slice::from_raw_parts(self.0, len) }
    }
}

/// One layer as two phases: `x` (the padded input) → stacked outputs in
/// `stack` → gated blend into `y`.
#[allow(clippy::too_many_arguments)]
fn layer(
    phases: &Phases,
    first_phase: usize,
    l: &ExpertLayer,
    kernel: Kernel,
    alpha: &[f32],
    (x, x_len): (Shared, usize),
    stack: Shared,
    y: Shared,
    activate: bool,
) {
    let panels = l.weight.padded_rows() / PANEL;
    phases.run(first_phase, panels.div_ceil(PANELS_PER_BAND), |b| {
        let (p0, p1) = (b * PANELS_PER_BAND, ((b + 1) * PANELS_PER_BAND).min(panels));
        // SAFETY: the input was completed in an earlier phase and nobody
        // writes it in this one; this band's stack rows p0·PANEL..p1·PANEL
        // (inside the scratch's padded stack) are written by this claim only.
        unsafe { l.weight.multiply_panels(kernel, x.whole(x_len), stack.band(p0 * PANEL, p1 * PANEL), p0..p1) };
    });
    let out = l.outputs;
    phases.run(first_phase + 1, out.div_ceil(ROWS_PER_BAND), |b| {
        let (r0, r1) = (b * ROWS_PER_BAND, ((b + 1) * ROWS_PER_BAND).min(out));
        // SAFETY: the stack was completed in the last phase and is read-only
        // now; rows r0..r1 of `y` (which holds at least `out`) are written by
        // this claim only.
        unsafe {
            let z = stack.whole(l.weight.padded_rows());
            crate::kernels::blend_rows(kernel, z, alpha, &l.bias, out, r0, y.band(r0, r1), activate);
        }
    });
}

impl Mann {
    /// One character (`input` of [`Mann::row_inputs`] values) on the
    /// threads `run` lends (it calls its task with each thread's index, the
    /// caller's first), with `s` (made for this model, capacity ≥ 1) and
    /// `phases`, which no other step uses meanwhile. The sizes were checked
    /// by the caller.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn forward_split(
        &self,
        run: &Runner<'_>,
        phases: &Phases,
        input: &[f32],
        output: &mut [f32],
        alpha: &mut [f32],
        s: &mut Scratch,
    ) {
        let c = &self.config;
        let (ip, hp) = (round_up(c.inputs, CHUNK), round_up(c.hidden, CHUNK));
        self.prepare_row(input.iter(), &mut s.x[..ip], alpha, &mut s.gating);
        debug_assert!(output.len() >= c.outputs && s.h0.len() >= hp && s.h1.len() >= hp);
        let kernel = self.kernel;
        let alpha: &[f32] = alpha;
        let (x, h0, h1) = (Shared(s.x.as_mut_ptr()), Shared(s.h0.as_mut_ptr()), Shared(s.h1.as_mut_ptr()));
        let (stack, out) = (Shared(s.stack.as_mut_ptr()), Shared(output.as_mut_ptr()));
        let [l0, l1, l2] = &self.layers;
        phases.reset();
        run(&|_| {
            layer(phases, 0, l0, kernel, alpha, (x, ip), stack, h0, true);
            layer(phases, 2, l1, kernel, alpha, (h0, hp), stack, h1, true);
            layer(phases, 4, l2, kernel, alpha, (h1, hp), stack, out, false);
        });
        self.y_norm.denormalise(output);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every item of every phase is done exactly once whichever helpers
    /// join, and no thread starts a phase before the last one is done.
    #[test]
    fn helpers_claim_every_band_once_in_phase_order() {
        for threads in [1, 2, 3] {
            let pool = HelperPool::new(threads).unwrap();
            let phases = Phases::new();
            let counts: Vec<AtomicUsize> = (0..PHASES * 10).map(|_| AtomicUsize::new(0)).collect();
            for _ in 0..300 {
                phases.reset();
                counts.iter().for_each(|c| c.store(0, Ordering::Relaxed));
                pool.run(&|_| {
                    for p in 0..PHASES {
                        phases.run(p, 10, |i| {
                            if p > 0 {
                                assert!((0..10).all(|j| counts[(p - 1) * 10 + j].load(Ordering::Acquire) == 1));
                            }
                            counts[p * 10 + i].fetch_add(1, Ordering::AcqRel);
                        });
                    }
                });
                assert!(counts.iter().all(|c| c.load(Ordering::Relaxed) == 1), "{threads} threads");
            }
        }
    }
}
