//! The update node's evaluations, on a thread of the lowest scheduling priority.
//!
//! After an update the node publishes the new policy and context distribution first, and the
//! next iteration's episodes start from them (curriculum, policy, environment nodes, and the
//! DDS threads of each) while the node evaluates the policy it has just published. The
//! evaluation is off the run's critical path; those hops are on it. On a machine with fewer
//! cores than busy threads (2 cores, 6 processes for a graph with 3 environment nodes) an
//! evaluation at normal priority takes a core from them, and every hop waits in the run
//! queue. At nice 19 it runs on what they leave: the evaluation's outcome, and so the run, is
//! the same, only the order in which the kernel runs threads changes.

use std::sync::mpsc;
use std::thread;

use sprl_core::step::{Evaluated, Evaluation, StepError};

/// The nice value of the evaluation thread: the lowest priority.
const NICE: i32 = 19;

/// A thread that runs [`Evaluation`]s one at a time at the lowest priority.
#[derive(Debug)]
pub struct BackgroundEvaluator {
    jobs: Option<mpsc::Sender<Evaluation>>,
    done: mpsc::Receiver<Result<Evaluated, StepError>>,
    thread: Option<thread::JoinHandle<()>>,
}

/// What became of lowering the thread's priority.
#[derive(Debug)]
pub enum Priority {
    /// The thread runs at nice 19.
    Lowered,
    /// The kernel refused; the thread runs at the node's priority.
    Unchanged(std::io::Error),
}

impl BackgroundEvaluator {
    /// Starts the thread, and says whether its priority could be lowered (on Linux the nice
    /// value is per thread, and the threads an evaluation spawns inherit it).
    pub fn start() -> std::io::Result<(BackgroundEvaluator, Priority)> {
        let (jobs, inbox) = mpsc::channel::<Evaluation>();
        let (outbox, done) = mpsc::channel();
        let (told, priority) = mpsc::channel();
        let thread = thread::Builder::new()
            .name("evaluation".into())
            .spawn(move || {
                let tid = rustix::thread::gettid();
                let p = match rustix::process::setpriority_process(Some(tid), NICE) {
                    Ok(()) => Priority::Lowered,
                    Err(e) => Priority::Unchanged(e.into()),
                };
                if told.send(p).is_err() {
                    return;
                }
                for evaluation in inbox {
                    if outbox.send(evaluation.run()).is_err() {
                        return;
                    }
                }
            })?;
        let p = priority
            .recv()
            .map_err(|_| std::io::Error::other("the evaluation thread ended at its start"))?;
        let evaluator = BackgroundEvaluator {
            jobs: Some(jobs),
            done,
            thread: Some(thread),
        };
        Ok((evaluator, p))
    }

    /// Runs `evaluation` on the thread and waits for its outcome.
    pub fn run(&self, evaluation: Evaluation) -> Result<Evaluated, StepError> {
        const LOST: &str = "the evaluation thread ended (it panicked)";
        self.jobs
            .as_ref()
            .expect("jobs are open until drop")
            .send(evaluation)
            .expect(LOST);
        self.done.recv().expect(LOST)
    }
}

impl Drop for BackgroundEvaluator {
    fn drop(&mut self) {
        // Closing the channel ends the thread's loop.
        self.jobs.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thread_runs_at_the_lowest_priority() {
        let (b, p) = BackgroundEvaluator::start().unwrap();
        assert!(matches!(p, Priority::Lowered), "{p:?}");
        drop(b);
    }
}
