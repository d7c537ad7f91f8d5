//! Property tests of the command-line and parameter-file parsers on hostile input: the
//! `--ros-args` parser ([`RosArgs::parse`]) and a node's whole start-up ([`shell::start`]) on
//! random argument lists built from the real options, `-p` values of random text; ROS 2
//! parameter files ([`params::read_file`], and the setting loader [`Setting::from_yaml_str`])
//! of random bytes and of the shipped setting files with a byte replaced, cut short or
//! overwritten. Properties: no panic, no hang; a rejection names what it rejects (the option,
//! the rule, the parameter and its value, the file). `PROPTEST_CASES` sets the cases per
//! property (README, "Fuzzing").

#[path = "../../tests/fuzz_support/mod.rs"]
mod fuzz_support;

use fuzz_support::{check, mutation};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use sprl_core::config::Setting;
use sprl_nodes::args::{ArgsError, RosArgs};
use sprl_nodes::params;
use sprl_nodes::role::Role;
use sprl_nodes::shell;

/// Cases per property in CI.
const CASES: u32 = 300;

/// Short text of any characters, biased towards the ones the parsers split on.
fn word() -> impl Strategy<Value = String> {
    let c = prop_oneof![
        4 => any::<char>(),
        2 => prop::sample::select(vec![':', '=', '.', '/', '-', '_', '[', ']', '{', '}', ',', ' ', '"', '\'', '*', '&', '!', '#', '\n']),
        3 => prop::sample::select(vec!['a', 'b', 'x', '0', '1']),
    ];
    proptest::collection::vec(c, 0..10).prop_map(|c| c.into_iter().collect())
}

/// One command-line token: an option, a rule, or anything.
fn token() -> impl Strategy<Value = String> {
    let option = prop::sample::select(vec![
        "--ros-args",
        "-p",
        "--param",
        "-r",
        "--remap",
        "--params-file",
        "--log-level",
        "--",
        "-e",
        "--enclave",
        "--log-config-file",
        "--enable-rosout-logs",
        "--disable-stdout-logs",
    ])
    .prop_map(str::to_string);
    prop_oneof![
        3 => option,
        2 => (word(), word()).prop_map(|(a, b)| format!("{a}:={b}")),
        1 => (word(), word(), word()).prop_map(|(n, a, b)| format!("{n}:{a}:={b}")),
        1 => prop::sample::select(vec!["__ns:=/x", "__node:=y", "seed:=3", "epsilon:=0.3", "update:epsilon:=[1, 2]"]).prop_map(str::to_string),
        1 => word(),
    ]
}

fn tokens() -> impl Strategy<Value = Vec<String>> {
    proptest::collection::vec(token(), 0..12)
}

/// A rejection of `args` must quote the token (or the part of it) it rejects.
fn named(args: &[String], e: &ArgsError) -> Result<String, TestCaseError> {
    let text = e.to_string();
    let (label, quoted) = match e {
        ArgsError::MissingValue(option) => ("missing value", option.clone()),
        ArgsError::NoAssignment { rule, .. } => ("no :=", rule.clone()),
        ArgsError::BadValue { name, value, .. } => {
            prop_assert!(text.contains(name.as_str()), "{}", text);
            ("bad value", value.clone())
        }
        ArgsError::Unknown(arg) => ("unknown", arg.clone()),
    };
    prop_assert!(
        text.contains(quoted.as_str()),
        "{} does not quote {:?}",
        text,
        quoted
    );
    prop_assert!(
        args.iter().any(|a| a.contains(quoted.as_str())),
        "{} quotes {:?}, which is in no argument",
        text,
        quoted
    );
    Ok(format!("rejected: {label}"))
}

#[test]
fn ros_args_parse_or_name_the_bad_argument() {
    check("--ros-args: random arguments", CASES, tokens(), |args| {
        match RosArgs::parse(args.clone()) {
            Ok(parsed) => {
                // What parsed is usable: resolving names and rules does not panic either.
                let _ = parsed.resolved_node_name("update");
                let _ = parsed.resolved_namespace("update", "/sprl");
                let _ = parsed.params_for("update").count();
                let _ = parsed.remaps_for("update").count();
                Ok("parsed".into())
            }
            Err(e) => named(&args, &e),
        }
    });
}

#[test]
fn parameter_values_parse_or_name_the_parameter() {
    let value = prop_oneof![
        word(),
        proptest::collection::vec(any::<u8>(), 0..40)
            .prop_map(|b| String::from_utf8_lossy(&b).into_owned()),
    ];
    check("-p name:=VALUE: random values", CASES, value, |value| {
        let args = vec![
            "--ros-args".to_string(),
            "-p".into(),
            format!("epsilon:={value}"),
        ];
        match RosArgs::parse(args.clone()) {
            Ok(parsed) => {
                prop_assert_eq!(parsed.params.len(), 1);
                Ok("parsed".into())
            }
            Err(e) => named(&args, &e),
        }
    });
}

#[test]
fn a_node_start_up_survives_any_arguments() {
    let args = (any::<bool>(), tokens()).prop_map(|(ros, mut args)| {
        if ros {
            args.insert(0, "--ros-args".into());
        }
        args
    });
    check(
        "update node start-up: random arguments",
        CASES / 3,
        args,
        |args| {
            // The files named here do not exist: a --params-file must be refused by name.
            let files: Vec<String> = args
                .windows(2)
                .filter(|w| w[0] == "--params-file")
                .map(|w| w[1].clone())
                .collect();
            match shell::start(Role::Update, args) {
                Ok(_) => Ok("started".into()),
                Err(e) => {
                    let text = e.to_string();
                    prop_assert!(!text.is_empty());
                    if let shell::StartupError::Params(_) = &e {
                        prop_assert!(
                            files.iter().any(|f| text.contains(f.as_str())),
                            "{} names none of {:?}",
                            text,
                            files
                        );
                    }
                    let kind = format!("{e:?}");
                    Ok(format!(
                        "rejected: {}",
                        kind.split(['(', ' ', '{']).next().unwrap_or("?")
                    ))
                }
            }
        },
    );
}

/// The text of a shipped setting file.
fn shipped(name: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../launch_scripts/params")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn scratch_file(text: &[u8]) -> std::path::PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    let dir = std::env::temp_dir().join(format!("sprl-args-fuzz-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("params.yaml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Both parsers of parameter files on `text`: the node's (`params::read_file`, then what a
/// node does with the mapping) and the setting loader's. Labels the outcome. One case in 64
/// goes through a file; the others give the text to the parsers directly (`params::from_text`,
/// `Setting::from_yaml_str`), which is what the file readers do after reading, so that a
/// million cases do not spend their time creating files.
fn parse_file(text: &[u8]) -> Result<String, TestCaseError> {
    let through_file = text.len().is_multiple_of(64);
    let (path, shown) = if through_file {
        let path = scratch_file(text);
        let shown = path.display().to_string();
        (Some(path), shown)
    } else {
        (None, "fuzz.yaml".to_string())
    };
    let read = match (&path, std::str::from_utf8(text)) {
        (Some(path), _) => params::read_file(path),
        (None, Ok(t)) => params::from_text(t, shown.clone()),
        (None, Err(_)) => Err(params::ParamsError::Format {
            path: shown.clone(),
            reason: "not UTF-8".into(),
        }),
    };
    let node = match read {
        Ok(file) => {
            let tree = params::node_parameters(&[file], "/sprl", "update");
            for (name, value) in params::flatten(&tree) {
                let _ = params::to_parameter_value(&value);
                let _ = params::get_dotted(&tree, &name);
            }
            "read"
        }
        Err(e) => {
            let message = e.to_string();
            prop_assert!(
                message.contains(&shown),
                "{} does not name the file",
                message
            );
            "rejected"
        }
    };
    // The setting loader takes text: bytes that are not UTF-8 are given to it as lossy text.
    let text = String::from_utf8_lossy(text);
    let setting = match Setting::from_yaml_str(&text, "fuzz", &shown) {
        Ok(_) => "loaded",
        Err(e) => {
            let message = e.to_string();
            prop_assert!(
                message.contains(&shown),
                "{} does not name the file",
                message
            );
            "rejected"
        }
    };
    if let Some(path) = path {
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }
    Ok(format!("node {node}, setting {setting}"))
}

#[test]
fn parameter_files_of_random_bytes() {
    let text = prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..200),
        proptest::collection::vec(word(), 0..20).prop_map(|w| w.concat().into_bytes()),
    ];
    check("parameter file: random bytes", CASES, text, |text| {
        parse_file(&text)
    });
}

#[test]
fn damaged_setting_files() {
    let files = [
        "gate-precision.yaml",
        "reacher-obstacle.yaml",
        "gate-global-authors.yaml",
    ]
    .map(shipped);
    check(
        "parameter file: damaged shipped settings",
        CASES,
        (0..files.len(), mutation()),
        |(i, m)| parse_file(&m.apply(files[i].as_bytes())),
    );
}

/// Nesting and aliases beyond reason: a `-p` value and a parameter file 10,000 levels deep,
/// and a file of aliases that would expand to 10^9 entries ("billion laughs"), are refused
/// with the YAML parser's message, quickly, without exhausting the stack or memory. (The YAML
/// parser's time grows with the square of the depth inside a block mapping: 0.2 s at 10,000
/// levels, 12 s at 100,000, in a debug build; README, "Not done yet".)
#[test]
fn deep_and_explosive_yaml_is_refused() {
    let deep = "[".repeat(10_000);
    let started = std::time::Instant::now();
    let e =
        RosArgs::parse(["--ros-args".to_string(), "-p".into(), format!("x:={deep}")]).unwrap_err();
    assert!(matches!(e, ArgsError::BadValue { .. }), "{e}");
    assert!(e.to_string().contains("parameter `x`"), "{e}");
    let mut laughs = String::from(
        "a: &a [\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\",\"lol\"]\n",
    );
    for (prev, next) in ('a'..='h').zip('b'..='i') {
        laughs.push_str(&format!("{next}: &{next} [*{prev},*{prev},*{prev},*{prev},*{prev},*{prev},*{prev},*{prev},*{prev},*{prev}]\n"));
    }
    for text in [
        format!("update:\n  ros__parameters:\n    x: {deep}\n"),
        laughs,
    ] {
        let path = scratch_file(text.as_bytes());
        let e = params::read_file(&path).unwrap_err();
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
        let e = Setting::from_yaml_str(&text, "fuzz", "deep.yaml").unwrap_err();
        assert!(e.to_string().contains("deep.yaml"), "{e}");
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }
    assert!(started.elapsed() < std::time::Duration::from_secs(10));
}
