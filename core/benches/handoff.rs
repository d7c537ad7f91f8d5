//! What handing work to another thread costs on this machine: a scoped thread spawned and
//! joined, and a round trip to a waiting thread through a mutex and condition variable. A
//! Hessian's Gram matrix on the gate (1000 x 51) takes a few hundred microseconds; splitting
//! it over two threads pays only if a hand-off costs far less than half of that.
//!
//! `cargo bench -p sprl-core --bench handoff`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::sync::{Arc, Condvar, Mutex};

/// A thread that answers each odd counter value by making it even.
struct Echo {
    state: Arc<(Mutex<u64>, Condvar)>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Echo {
    fn start() -> Self {
        let state = Arc::new((Mutex::new(0u64), Condvar::new()));
        let theirs = Arc::clone(&state);
        let thread = std::thread::spawn(move || {
            let (lock, wake) = &*theirs;
            let mut v = lock.lock().expect("echo lock");
            loop {
                while *v % 2 == 0 {
                    v = wake.wait(v).expect("echo wait");
                }
                if *v == u64::MAX {
                    return;
                }
                *v += 1;
                wake.notify_all();
            }
        });
        Self {
            state,
            thread: Some(thread),
        }
    }

    fn round_trip(&self) {
        let (lock, wake) = &*self.state;
        let mut v = lock.lock().expect("lock");
        *v += 1;
        wake.notify_all();
        while *v % 2 == 1 {
            v = wake.wait(v).expect("wait");
        }
    }
}

impl Drop for Echo {
    fn drop(&mut self) {
        let (lock, wake) = &*self.state;
        *lock.lock().expect("lock") = u64::MAX;
        wake.notify_all();
        if let Some(t) = self.thread.take() {
            t.join().expect("echo thread");
        }
    }
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("thread hand-off");
    group.bench_function("scoped spawn and join", |b| {
        b.iter(|| std::thread::scope(|s| s.spawn(|| black_box(1)).join()))
    });
    let echo = Echo::start();
    group.bench_function("condvar round trip", |b| b.iter(|| echo.round_trip()));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
