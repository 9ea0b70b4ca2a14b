//! A fixed set of worker threads that run one task per step in lock-step.
//!
//! General-purpose pools (rayon) allocate now and then on their job queues;
//! a crowd step must allocate nothing, and it only ever needs "run this
//! closure on every thread, wait for all", which two barriers give exactly.
//!
//! On `wasm32` ([`os_threads`]) no pool starts a thread: everything runs
//! on the calling thread.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier, Mutex};
use std::thread::JoinHandle;

type Task = dyn Fn(usize) + Sync;

/// The threads, counting the caller, that a pool asked for `threads` runs
/// on here: on `wasm32` the caller alone, since its `std` starts no thread
/// (`wasm32-unknown-unknown` and `wasm32-wasip1` refuse; threads in a page
/// would be Web Workers on shared memory, which needs a page served
/// cross-origin isolated and a `std` rebuilt with atomics), so the network
/// in a page runs single-threaded, with the same results.
pub(crate) fn os_threads(threads: usize) -> usize {
    if cfg!(target_arch = "wasm32") { 1 } else { threads.max(1) }
}

/// A lifetime-erased pointer to the current task; only dereferenced between
/// the two barriers of [`StepPool::run`], while the task is borrowed.
#[derive(Clone, Copy)]
struct TaskPtr(*const Task);
// SAFETY: the pointee is `Sync` and outlives every use (see `run`).
unsafe impl Send for TaskPtr {}

struct Shared {
    start: Barrier,
    done: Barrier,
    task: Mutex<Option<TaskPtr>>,
    stop: AtomicBool,
    panicked: AtomicBool,
}

pub(crate) struct StepPool {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl StepPool {
    /// `threads` in all, counting the calling thread.
    pub(crate) fn new(threads: usize) -> std::io::Result<Self> {
        // Threads are spawned first and handed the shared state afterwards,
        // so the barriers count exactly the threads that really started.
        let mut senders = Vec::new();
        let mut workers = Vec::new();
        for t in 1..os_threads(threads) {
            let (tx, rx) = std::sync::mpsc::channel::<Arc<Shared>>();
            let handle = std::thread::Builder::new().name(format!("mann-crowd-{t}")).spawn(move || {
                if let Ok(s) = rx.recv() {
                    worker(&s, t);
                }
            })?;
            senders.push(tx);
            workers.push(handle);
        }
        let n = workers.len() + 1;
        let shared = Arc::new(Shared {
            start: Barrier::new(n),
            done: Barrier::new(n),
            task: Mutex::new(None),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
        });
        for tx in senders {
            // A worker that cannot receive has already exited; joined on drop.
            let _ = tx.send(Arc::clone(&shared));
        }
        let pool = Self { shared, workers };
        // One empty step: every worker has started (a thread's start
        // allocates), so that no step allocates.
        pool.run(&|_| {});
        Ok(pool)
    }

    pub(crate) fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Runs `f(t)` for every thread index `t` (0 on the calling thread) and
    /// returns when all have finished.
    pub(crate) fn run(&self, f: &(dyn Fn(usize) + Sync + '_)) {
        if self.workers.is_empty() {
            f(0);
            return;
        }
        // SAFETY: only the lifetime is erased; workers use the pointer
        // strictly before `done.wait()` below, while `f` is still borrowed.
        let ptr: *const Task = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync + '_), &'static Task>(f) };
        *self.shared.task.lock().unwrap_or_else(|e| e.into_inner()) = Some(TaskPtr(ptr));
        self.shared.start.wait();
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(0)));
        self.shared.done.wait();
        *self.shared.task.lock().unwrap_or_else(|e| e.into_inner()) = None;
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if self.shared.panicked.swap(false, Ordering::AcqRel) {
            panic!("a crowd worker thread panicked");
        }
    }
}

impl Drop for StepPool {
    fn drop(&mut self) {
        if self.workers.is_empty() {
            return;
        }
        self.shared.stop.store(true, Ordering::Release);
        self.shared.start.wait();
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

fn worker(s: &Shared, t: usize) {
    loop {
        s.start.wait();
        if s.stop.load(Ordering::Acquire) {
            break;
        }
        let task = *s.task.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(TaskPtr(f)) = task {
            // SAFETY: `run` keeps the task borrowed until `done`.
            let f = unsafe { &*f };
            if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(t))).is_err() {
                s.panicked.store(true, Ordering::Release);
            }
        }
        s.done.wait();
    }
}
