//! The property-test driver shared by the fuzz tests of the workspace (`msgs/tests/cdr_fuzz.rs`,
//! `rosbag/tests/bag_fuzz.rs`, `nodes/tests/args_fuzz.rs`, included with `#[path]`).
//!
//! [`check`] runs a proptest property for a number of cases, counts what each case came to
//! (the label the property returns: "decoded", "rejected: ...") and prints the tally, so a run
//! reports what it found, not only that nothing failed. The number of cases is the property's
//! default, or `PROPTEST_CASES` when set: CI runs the defaults (a few thousand cases in all);
//! the bench-mode run (README, "Fuzzing") sets `PROPTEST_CASES=1000000`. A case that takes
//! longer than [`HANG`] fails as a hang; a failure is shrunk and reported with its input.

#![allow(dead_code)]

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use proptest::strategy::Strategy;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

/// A single case slower than this is a hang.
pub const HANG: Duration = Duration::from_secs(5);

/// The number of cases: `PROPTEST_CASES` if set, else `default`.
pub fn cases(default: u32) -> u32 {
    match std::env::var("PROPTEST_CASES") {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("PROPTEST_CASES={v:?} is not a number of cases")),
        Err(_) => default,
    }
}

/// Runs `property` on `cases(default_cases)` inputs drawn from `strategy`; each case returns
/// the label of its outcome. Panics with the shrunk failing input if a case fails (an `Err`, a
/// panic, or a hang), else prints the tally of labels and returns it.
pub fn check<S: Strategy>(
    name: &str,
    default_cases: u32,
    strategy: S,
    property: impl Fn(S::Value) -> Result<String, TestCaseError>,
) -> BTreeMap<String, u64> {
    let n = cases(default_cases);
    let config = Config {
        cases: n,
        failure_persistence: None,
        // Shrinking a failure of a million-case run must not take as long as the run.
        max_shrink_iters: 4096,
        ..Config::default()
    };
    let tally = RefCell::new(BTreeMap::<String, u64>::new());
    let start = Instant::now();
    let mut runner = TestRunner::new(config);
    let outcome = runner.run(&strategy, |input| {
        let begun = Instant::now();
        let label = property(input)?;
        let took = begun.elapsed();
        if took > HANG {
            return Err(TestCaseError::fail(format!(
                "took {took:?} (over {HANG:?}): a hang"
            )));
        }
        *tally.borrow_mut().entry(label).or_default() += 1;
        Ok(())
    });
    if let Err(e) = outcome {
        panic!("{name}: {e}");
    }
    let tally = tally.into_inner();
    let mut line = format!("{name}: {n} cases in {:.2?}:", start.elapsed());
    for (label, count) in &tally {
        line.push_str(&format!(" {label} {count};"));
    }
    println!("{line}");
    tally
}

/// A valid encoding mutated the way damage does: a byte replaced, the input cut, a run of
/// random bytes written over it, or a 32-bit word set to a large value (a length prefix of
/// 2^31 and the like).
#[derive(Debug, Clone)]
pub enum Mutation {
    /// The byte at `at % len` becomes `value`.
    Flip { at: usize, value: u8 },
    /// Only the first `keep % (len + 1)` bytes remain.
    Truncate { keep: usize },
    /// `bytes` overwrite the input from `at % len`.
    Overwrite { at: usize, bytes: Vec<u8> },
    /// The 4 bytes at `at % len` (little-endian) become `value`.
    Word { at: usize, value: u32 },
}

/// Any [`Mutation`].
pub fn mutation() -> impl Strategy<Value = Mutation> {
    use proptest::prelude::*;
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(at, value)| Mutation::Flip { at, value }),
        any::<usize>().prop_map(|keep| Mutation::Truncate { keep }),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(at, bytes)| Mutation::Overwrite { at, bytes }),
        (
            any::<usize>(),
            prop_oneof![
                Just(0x8000_0000u32),
                Just(u32::MAX),
                Just(0x7fff_ffff),
                any::<u32>()
            ]
        )
            .prop_map(|(at, value)| Mutation::Word { at, value }),
    ]
}

impl Mutation {
    /// `bytes` with the mutation applied.
    pub fn apply(&self, bytes: &[u8]) -> Vec<u8> {
        let mut out = bytes.to_vec();
        if out.is_empty() {
            return out;
        }
        let len = out.len();
        match self {
            Mutation::Flip { at, value } => out[at % len] = *value,
            Mutation::Truncate { keep } => out.truncate(keep % (len + 1)),
            Mutation::Overwrite { at, bytes } => {
                for (i, b) in bytes.iter().enumerate() {
                    if let Some(slot) = out.get_mut(at % len + i) {
                        *slot = *b;
                    }
                }
            }
            Mutation::Word { at, value } => {
                for (i, b) in value.to_le_bytes().iter().enumerate() {
                    if let Some(slot) = out.get_mut(at % len + i) {
                        *slot = *b;
                    }
                }
            }
        }
        out
    }
}
