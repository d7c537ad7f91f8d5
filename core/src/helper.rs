//! Helper threads that wait for work by spinning, for the in-process runner: a thread woken
//! from sleep takes about 75 µs on this machine to start working (`cargo bench -p sprl-core
//! --bench handoff`), and a gate iteration, episodes, update and evaluation, takes about
//! 1.7 ms, with two or three hand-offs in it. A helper that has just finished a job spins
//! (checking for the next one, yielding to any other runnable thread) for [`SPIN`] before it
//! sleeps, so the jobs of a running training loop start at once.
//!
//! The helpers live in a [`std::thread::scope`] for the whole run; a job is any closure
//! that borrows only what outlives the scope. [`Helpers::map`] shares the items of a map
//! between the calling thread and the helpers (each takes the next item not yet taken), and
//! [`Helpers::submit`] runs one job on a helper and returns a [`Slot`] for its result.
//! Which thread computes what never changes a result: each item's result is a function of the
//! item alone, and results are kept in item order.

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::Scope;
use std::time::{Duration, Instant};

/// How long a helper (or a thread waiting for a result) spins before it sleeps.
pub const SPIN: Duration = Duration::from_millis(3);

type Job<'env> = Box<dyn FnOnce() + Send + 'env>;

/// The queue the helpers take jobs from.
pub struct Helpers<'env> {
    queue: Mutex<VecDeque<Job<'env>>>,
    queued: AtomicUsize,
    wake: Condvar,
    stop: AtomicBool,
    threads: usize,
}

impl std::fmt::Debug for Helpers<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Helpers")
            .field("threads", &self.threads)
            .field("queued", &self.queued.load(Ordering::Relaxed))
            .finish()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A job's panic is caught (and reported through its slot), so a poisoned lock holds
    // consistent data.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl<'env> Helpers<'env> {
    /// A queue for `threads` helpers; [`Helpers::start`] starts them.
    pub fn new(threads: usize) -> Self {
        Self {
            queue: Mutex::new(VecDeque::new()),
            queued: AtomicUsize::new(0),
            wake: Condvar::new(),
            stop: AtomicBool::new(false),
            threads,
        }
    }

    /// Starts the helper threads in `scope`; they run until [`Helpers::stop`].
    pub fn start<'scope, 'outer>(&'scope self, scope: &'scope Scope<'scope, 'outer>)
    where
        'env: 'scope,
    {
        for _ in 0..self.threads {
            scope.spawn(|| self.work());
        }
    }

    /// Lets the helpers finish the queued jobs and end; the scope then joins them.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Release);
        let _queue = lock(&self.queue);
        self.wake.notify_all();
    }

    fn pop(&self) -> Option<Job<'env>> {
        if self.queued.load(Ordering::Acquire) == 0 {
            return None;
        }
        let job = lock(&self.queue).pop_front();
        if job.is_some() {
            self.queued.fetch_sub(1, Ordering::AcqRel);
        }
        job
    }

    fn work(&self) {
        loop {
            let mut idle = Instant::now();
            while idle.elapsed() < SPIN {
                if let Some(job) = self.pop() {
                    job();
                    idle = Instant::now();
                } else if self.stop.load(Ordering::Acquire) {
                    return;
                } else {
                    spin_once();
                }
            }
            let mut queue = lock(&self.queue);
            while queue.is_empty() && !self.stop.load(Ordering::Acquire) {
                queue = self
                    .wake
                    .wait(queue)
                    .unwrap_or_else(PoisonError::into_inner);
            }
            if queue.is_empty() {
                return;
            }
        }
    }

    /// Runs `job` on a helper; its result (or its panic) arrives in the returned slot.
    pub fn submit<T: Send + 'env>(&self, job: impl FnOnce() -> T + Send + 'env) -> Slot<T> {
        let slot = Slot::new();
        let theirs = slot.clone();
        self.push(Box::new(move || {
            theirs.fill(catch_unwind(AssertUnwindSafe(job)).map_err(|_| Panicked));
        }));
        slot
    }

    fn push(&self, job: Job<'env>) {
        let mut queue = lock(&self.queue);
        queue.push_back(job);
        self.queued.fetch_add(1, Ordering::AcqRel);
        self.wake.notify_one();
    }

    /// `f` over `items`, in item order, on the calling thread and on any helper that is free
    /// while it runs: each takes the next item no one has taken. With no helpers, a plain map.
    /// The error of the first failing item in item order is returned.
    ///
    /// # Panics
    /// If `f` panics on any thread.
    pub fn map<T, R, E>(
        &self,
        items: Arc<Vec<T>>,
        f: impl Fn(&T) -> Result<R, E> + Send + Sync + 'env,
    ) -> Result<Vec<R>, E>
    where
        T: Send + Sync + 'env,
        R: Send + 'env,
        E: Send + 'env,
    {
        if self.threads == 0 || items.len() < 2 {
            return items.iter().map(&f).collect();
        }
        let shared = Arc::new(Shared {
            items,
            f,
            next: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            results: Mutex::new(Vec::new()),
        });
        for _ in 0..self.threads {
            let theirs = Arc::clone(&shared);
            self.push(Box::new(move || theirs.run()));
        }
        shared.run();
        let n = shared.items.len();
        let start = Instant::now();
        while shared.done.load(Ordering::Acquire) < n {
            if start.elapsed() < SPIN {
                spin_once();
            } else {
                std::thread::sleep(Duration::from_micros(50));
            }
        }
        assert!(
            !shared.panicked.load(Ordering::Acquire),
            "an episode panicked on a helper thread"
        );
        let mut results = std::mem::take(&mut *lock(&shared.results));
        results.sort_unstable_by_key(|(i, _)| *i);
        results.into_iter().map(|(_, r)| r).collect()
    }
}

/// One busy-wait step: a spin hint, and a yield so that a waiting thread never keeps a
/// runnable one from a core.
fn spin_once() {
    for _ in 0..64 {
        std::hint::spin_loop();
    }
    std::thread::yield_now();
}

/// The state of one [`Helpers::map`].
struct Shared<T, R, E, F> {
    items: Arc<Vec<T>>,
    f: F,
    next: AtomicUsize,
    done: AtomicUsize,
    panicked: AtomicBool,
    results: Mutex<Vec<(usize, Result<R, E>)>>,
}

impl<T, R, E, F: Fn(&T) -> Result<R, E>> Shared<T, R, E, F> {
    /// Takes and computes items until none is left.
    fn run(&self) {
        let mut mine = Vec::new();
        loop {
            let i = self.next.fetch_add(1, Ordering::AcqRel);
            let Some(item) = self.items.get(i) else {
                break;
            };
            match catch_unwind(AssertUnwindSafe(|| (self.f)(item))) {
                Ok(r) => mine.push((i, r)),
                Err(_) => self.panicked.store(true, Ordering::Release),
            }
        }
        let finished = mine.len();
        lock(&self.results).extend(mine);
        self.done.fetch_add(finished, Ordering::AcqRel);
        // after a panic the caller stops waiting (and panics)
        if self.panicked.load(Ordering::Acquire) {
            self.done.store(self.items.len(), Ordering::Release);
        }
    }
}

/// The job panicked.
#[derive(Debug, Clone, Copy)]
pub struct Panicked;

/// A job's result once it is there, whether it is, and the wake-up of its waiter.
type SlotState<T> = (Mutex<Option<Result<T, Panicked>>>, AtomicBool, Condvar);

/// Where a submitted job's result arrives.
#[derive(Debug)]
pub struct Slot<T> {
    inner: Arc<SlotState<T>>,
}

impl<T> Clone for Slot<T> {
    /// Another handle on the same slot (the job's end fills it).
    fn clone(&self) -> Self {
        Self {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<T> Slot<T> {
    fn new() -> Self {
        Self {
            inner: Arc::new((Mutex::new(None), AtomicBool::new(false), Condvar::new())),
        }
    }

    fn fill(&self, value: Result<T, Panicked>) {
        let (value_lock, ready, wake) = &*self.inner;
        *lock(value_lock) = Some(value);
        ready.store(true, Ordering::Release);
        wake.notify_all();
    }

    /// Waits for the result: spinning for [`SPIN`], then asleep.
    pub fn wait(self) -> Result<T, Panicked> {
        let (value_lock, ready, wake) = &*self.inner;
        let start = Instant::now();
        while !ready.load(Ordering::Acquire) && start.elapsed() < SPIN {
            spin_once();
        }
        let mut value = lock(value_lock);
        loop {
            if let Some(v) = value.take() {
                return v;
            }
            value = wake.wait(value).unwrap_or_else(PoisonError::into_inner);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_keeps_item_order_and_reports_the_first_error() {
        let helpers = Helpers::new(2);
        std::thread::scope(|s| {
            helpers.start(s);
            let items: Arc<Vec<u32>> = Arc::new((0..500).collect());
            let squares = helpers.map(Arc::clone(&items), |x| Ok::<_, ()>(x * x));
            assert_eq!(squares, Ok((0..500).map(|x| x * x).collect::<Vec<_>>()));
            let failing = helpers.map(items, |&x| if x % 100 == 37 { Err(x) } else { Ok(x) });
            assert_eq!(failing, Err(37));
            let slot = helpers.submit(|| 6 * 7);
            assert_eq!(slot.wait().ok(), Some(42));
            let panics = helpers.submit(|| -> u32 { panic!("on purpose") });
            assert!(panics.wait().is_err());
            helpers.stop();
        });
    }

    #[test]
    fn without_helpers_a_map_is_a_plain_map() {
        let helpers = Helpers::new(0);
        let out = helpers.map(Arc::new(vec![1, 2, 3]), |x| Ok::<_, ()>(x + 1));
        assert_eq!(out, Ok(vec![2, 3, 4]));
    }
}
