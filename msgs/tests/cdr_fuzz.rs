//! Property tests of the CDR decoder ([`sprl_msgs::decode`]) on hostile bytes, for every
//! message of the package and the `MarkerArray` the graph publishes: random bytes, and valid
//! encodings (built from each message's `.msg` fields by an encoder written here, in both byte
//! orders) with a byte replaced, cut short, overwritten or a word set to 2^31. Properties: no
//! panic, no hang; a valid encoding decodes and re-encodes to the same bytes; a rejection is a
//! [`CdrError`] that names the field and a byte offset within the input. What the decoder
//! allocates is checked in `cdr_allocation.rs`. `PROPTEST_CASES` sets the cases per property
//! (README, "Fuzzing").

#[path = "../../tests/fuzz_support/mod.rs"]
mod fuzz_support;

use fuzz_support::{Mutation, check, mutation};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use sprl_msgs::foreign::visualization_msgs::{Marker, MarkerArray};
use sprl_msgs::msg::*;
use sprl_msgs::{CdrError, SprlMessage, decode, encode};

/// Cases per property in CI.
const CASES: u32 = 200;

/// A field value of one of the primitive types the package's `.msg` files use.
#[derive(Debug, Clone)]
enum Value {
    Bool(bool),
    I64(i64),
    U32(u32),
    F64(f64),
    Str(String),
    F64s(Vec<f64>),
    U32s(Vec<u32>),
    Bools(Vec<bool>),
}

fn text() -> impl Strategy<Value = String> {
    // No NUL: CDR strings end at it. Mapped rather than filtered, so that a million cases do
    // not run into proptest's limit of rejected draws.
    let c = any::<char>().prop_map(|c| if c == '\0' { '\u{1}' } else { c });
    proptest::collection::vec(c, 0..12).prop_map(|c| c.into_iter().collect())
}

/// Any value of the ROS type `ros_type` (floats by their bits: NaN, infinities, subnormals).
fn value(ros_type: &str) -> BoxedStrategy<Value> {
    let float = any::<u64>().prop_map(f64::from_bits);
    match ros_type {
        "bool" => any::<bool>().prop_map(Value::Bool).boxed(),
        "int64" => any::<i64>().prop_map(Value::I64).boxed(),
        "uint32" => any::<u32>().prop_map(Value::U32).boxed(),
        "float64" => float.prop_map(Value::F64).boxed(),
        "string" => text().prop_map(Value::Str).boxed(),
        "float64[]" => proptest::collection::vec(float, 0..20)
            .prop_map(Value::F64s)
            .boxed(),
        "uint32[]" => proptest::collection::vec(any::<u32>(), 0..20)
            .prop_map(Value::U32s)
            .boxed(),
        "bool[]" => proptest::collection::vec(any::<bool>(), 0..20)
            .prop_map(Value::Bools)
            .boxed(),
        other => panic!("no strategy for the field type {other}: add one"),
    }
}

/// Values for every field of `T`, in declaration order.
fn values<T: SprlMessage>() -> impl Strategy<Value = Vec<Value>> {
    T::FIELDS
        .iter()
        .map(|f| value(f.ros_type))
        .collect::<Vec<_>>()
}

/// CDR as ROS 2 peers write it, from the field list: natural alignment relative to the body,
/// NUL-terminated strings, `u32` counts before sequences.
struct Cdr {
    out: Vec<u8>,
    big: bool,
}

impl Cdr {
    fn align(&mut self, n: usize) {
        while !(self.out.len() - 4).is_multiple_of(n) {
            self.out.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        let b = if self.big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        };
        self.out.extend(b);
    }
    fn u64(&mut self, v: u64) {
        self.align(8);
        let b = if self.big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        };
        self.out.extend(b);
    }
    fn encode(values: &[Value], big: bool) -> Vec<u8> {
        let mut c = Cdr {
            out: vec![0, u8::from(!big), 0, 0],
            big,
        };
        for v in values {
            match v {
                Value::Bool(b) => c.out.push(u8::from(*b)),
                Value::I64(i) => c.u64(*i as u64),
                Value::U32(u) => c.u32(*u),
                Value::F64(f) => c.u64(f.to_bits()),
                Value::Str(s) => {
                    c.u32(s.len() as u32 + 1);
                    c.out.extend(s.as_bytes());
                    c.out.push(0);
                }
                Value::F64s(fs) => {
                    c.u32(fs.len() as u32);
                    for f in fs {
                        c.u64(f.to_bits());
                    }
                }
                Value::U32s(us) => {
                    c.u32(us.len() as u32);
                    for u in us {
                        c.u32(*u);
                    }
                }
                Value::Bools(bs) => {
                    c.u32(bs.len() as u32);
                    c.out.extend(bs.iter().map(|b| u8::from(*b)));
                }
            }
        }
        c.out
    }
}

/// The label of a decode outcome; a rejection must name the field and an offset within the
/// input, else the case fails.
fn outcome<T>(bytes: &[u8], result: Result<T, CdrError>) -> Result<String, TestCaseError> {
    let e = match result {
        Ok(_) => return Ok("decoded".into()),
        Err(e) => e,
    };
    let text = e.to_string();
    match &e {
        CdrError::TooShort { len } => {
            prop_assert_eq!(*len, bytes.len());
            prop_assert!(text.contains(&format!("{len} bytes")), "{}", text);
            Ok("rejected: too short".into())
        }
        CdrError::Representation(id) => {
            prop_assert_eq!(&id[..], &bytes[..2]);
            Ok("rejected: representation".into())
        }
        CdrError::Field {
            field,
            offset,
            len,
            source,
            ..
        } => {
            prop_assert_eq!(*len, bytes.len());
            prop_assert!(*offset <= *len, "offset {} beyond {} bytes", offset, len);
            prop_assert!(!field.is_empty());
            prop_assert!(
                text.contains(&format!("field `{field}` at byte {offset}")),
                "{}",
                text
            );
            let kind = format!("{source:?}");
            let kind = kind
                .split(['(', ' ', '{'])
                .next()
                .unwrap_or("?")
                .to_string();
            Ok(format!("rejected: {kind}"))
        }
        CdrError::Cdr(_) => Err(TestCaseError::fail(format!(
            "decode returned the encoder's error variant: {text}"
        ))),
    }
}

/// Random bytes behind a CDR header (or random bytes from the first byte on).
fn hostile() -> impl Strategy<Value = Vec<u8>> {
    let body = proptest::collection::vec(any::<u8>(), 0..160);
    prop_oneof![
        body.clone().prop_map(|b| [vec![0, 1, 0, 0], b].concat()),
        body.clone().prop_map(|b| [vec![0, 0, 0, 0], b].concat()),
        body,
    ]
}

fn properties<T: SprlMessage + serde::de::DeserializeOwned>() {
    let name = T::NAME;
    check(
        &format!("{name}: random bytes"),
        CASES,
        hostile(),
        |bytes| outcome(&bytes, decode::<T>(&bytes)),
    );
    check(
        &format!("{name}: valid encodings"),
        CASES,
        (values::<T>(), any::<bool>()),
        |(values, big)| {
            let bytes = Cdr::encode(&values, big);
            let message = decode::<T>(&bytes)
                .map_err(|e| TestCaseError::fail(format!("a valid {name} rejected: {e}")))?;
            if !big {
                // rustdds writes little-endian, with the same padding: the same bytes.
                prop_assert_eq!(encode(&message).unwrap(), bytes);
            }
            Ok("decoded".into())
        },
    );
    check(
        &format!("{name}: damaged encodings"),
        CASES,
        (values::<T>(), any::<bool>(), mutation()),
        |(values, big, m): (Vec<Value>, bool, Mutation)| {
            let bytes = m.apply(&Cdr::encode(&values, big));
            outcome(&bytes, decode::<T>(&bytes))
        },
    );
}

#[test]
fn context_batch() {
    properties::<ContextBatch>();
}

#[test]
fn context_distribution() {
    properties::<ContextDistribution>();
}

#[test]
fn episode_request_batch() {
    properties::<EpisodeRequestBatch>();
}

#[test]
fn episode_result_batch() {
    properties::<EpisodeResultBatch>();
}

#[test]
fn episode_retry() {
    properties::<EpisodeRetry>();
}

#[test]
fn iteration_summary() {
    properties::<IterationSummary>();
}

#[test]
fn policy() {
    properties::<Policy>();
}

#[test]
fn weights() {
    properties::<Weights>();
}

/// A marker array of `n` markers with a few points, colours and some text.
fn marker_array() -> impl Strategy<Value = MarkerArray> {
    let marker = (
        text(),
        any::<i32>(),
        proptest::collection::vec(any::<(f64, f64, f64)>(), 0..6),
        any::<bool>(),
        text(),
    )
        .prop_map(|(ns, id, points, frame_locked, text)| Marker {
            ns,
            id,
            points: points
                .into_iter()
                .map(|(x, y, z)| sprl_msgs::foreign::geometry_msgs::Point { x, y, z })
                .collect(),
            frame_locked,
            text,
            ..Marker::default()
        });
    proptest::collection::vec(marker, 0..4).prop_map(|markers| MarkerArray { markers })
}

#[test]
fn marker_array_properties() {
    check("MarkerArray: random bytes", CASES, hostile(), |bytes| {
        outcome(&bytes, decode::<MarkerArray>(&bytes))
    });
    check(
        "MarkerArray: damaged encodings",
        CASES,
        (marker_array(), mutation()),
        |(array, m)| {
            let valid = encode(&array).unwrap();
            let back: MarkerArray = decode(&valid)
                .map_err(|e| TestCaseError::fail(format!("a valid MarkerArray rejected: {e}")))?;
            prop_assert_eq!(encode(&back).unwrap(), valid.clone());
            let bytes = m.apply(&valid);
            outcome(&bytes, decode::<MarkerArray>(&bytes))
        },
    );
}

/// A rejection names the field and the offset: a cut `Weights` stops in `context_weights`.
#[test]
fn a_cut_message_names_the_field_and_offset() {
    let bytes = encode(&Weights {
        run_id: "r".into(),
        iteration: 2,
        policy_weights: vec![0.5; 3],
        context_weights: vec![0.25; 3],
    })
    .unwrap();
    let cut = &bytes[..bytes.len() - 4];
    let e = decode::<Weights>(cut).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("field `context_weights[2]` at byte"),
        "{text}"
    );
    assert!(text.contains(&format!("of {}", cut.len())), "{text}");
    assert!(text.contains("Weights"), "{text}");
    // A bad boolean names the flag.
    let mut summary = encode(&IterationSummary::default()).unwrap();
    let flag = IterationSummary::FIELDS
        .iter()
        .position(|f| f.ros_type == "bool")
        .expect("IterationSummary has a bool field");
    let field = IterationSummary::FIELDS[flag].name;
    // Find the byte of that flag: encode with the flag set and compare.
    let set = {
        let values: Vec<Value> = IterationSummary::FIELDS
            .iter()
            .enumerate()
            .map(|(i, f)| match f.ros_type {
                "bool" => Value::Bool(i == flag),
                "int64" => Value::I64(0),
                "uint32" => Value::U32(0),
                "float64" => Value::F64(0.0),
                "string" => Value::Str(String::new()),
                "float64[]" => Value::F64s(vec![]),
                "uint32[]" => Value::U32s(vec![]),
                "bool[]" => Value::Bools(vec![]),
                other => panic!("{other}"),
            })
            .collect();
        Cdr::encode(&values, false)
    };
    let at = (0..set.len())
        .find(|&i| set[i] != summary[i])
        .expect("the flag's byte");
    summary[at] = 7;
    let text = decode::<IterationSummary>(&summary)
        .unwrap_err()
        .to_string();
    // The decoder stops just past the byte it refused.
    assert!(
        text.contains(&format!("field `{field}` at byte {}", at + 1)),
        "{text}"
    );
    assert!(text.contains("Boolean"), "{text}");
}

/// Nested fields are named through the foreign types: a `MarkerArray` cut inside a point.
#[test]
fn a_nested_field_is_named_by_its_path() {
    let marker = Marker {
        points: vec![sprl_msgs::foreign::geometry_msgs::Point::default(); 2],
        ..Marker::default()
    };
    let bytes = encode(&MarkerArray {
        markers: vec![marker.clone(), marker],
    })
    .unwrap();
    // Some cut falls inside the second marker's second point's z.
    let mut found = false;
    for cut in (4..bytes.len()).rev() {
        let text = decode::<MarkerArray>(&bytes[..cut])
            .unwrap_err()
            .to_string();
        if text.contains("field `markers[1].points[1].z` at byte") {
            found = true;
            break;
        }
    }
    assert!(
        found,
        "no cut of a MarkerArray named markers[1].points[1].z"
    );
}
