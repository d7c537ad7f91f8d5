//! Parameter files that cannot be used: a YAML syntax error, a missing file, a path that no
//! one can read as a file, not even root (CI runs as root, which reads a mode-000 file
//! without trouble: so a directory, and a path through a regular file, `x.yaml/y`, which fails
//! with ENOTDIR), and bytes that are not UTF-8. Both readers are checked: the setting loader
//! behind `sprl train --params-file` and a node's first `--params-file`, and a node's further
//! `--params-file` (its own parameters). Each refuses with an error that names the file and
//! the cause, and `sprl train` writes nothing (no run directory, no bag).

mod bag_support;

use std::path::{Path, PathBuf};

use bag_support::{scratch, sprl};
use sprl_nodes::role::Role;
use sprl_nodes::shell;

/// (what, path, words the error must hold besides the path) for each bad file, made in `dir`.
fn bad_files(dir: &Path) -> Vec<(&'static str, PathBuf, &'static str)> {
    let syntax = dir.join("syntax.yaml");
    std::fs::write(
        &syntax,
        "update:\n  ros__parameters:\n    epsilon: [0.4\n    iterations: 3\n",
    )
    .unwrap();
    let directory = dir.join("directory.yaml");
    std::fs::create_dir_all(&directory).unwrap();
    let regular = dir.join("regular.yaml");
    std::fs::write(&regular, "{}\n").unwrap();
    let binary = dir.join("binary.yaml");
    std::fs::write(&binary, [0x66, 0x6f, 0xff, 0xfe, 0x0a]).unwrap();
    vec![
        ("a YAML syntax error", syntax, "line 3"),
        ("a missing file", dir.join("missing.yaml"), "No such file"),
        ("a directory", directory, "Is a directory"),
        (
            "a path through a file",
            regular.join("inner.yaml"),
            "Not a directory",
        ),
        ("bytes that are not UTF-8", binary, "UTF-8"),
    ]
}

#[test]
fn sprl_train_refuses_a_bad_parameter_file_by_name_and_writes_nothing() {
    let cwd = scratch("bad-files-train");
    for (what, path, cause) in bad_files(&cwd) {
        let out = cwd.join("run");
        let bag = cwd.join("bag");
        let (ok, _, err) = sprl(
            &cwd,
            &[
                "train",
                "--params-file",
                path.to_str().unwrap(),
                "--iterations",
                "2",
                "--quiet",
                "--out",
                out.to_str().unwrap(),
                "--bag",
                bag.to_str().unwrap(),
            ],
        );
        assert!(!ok, "{what}: sprl train succeeded");
        assert!(
            err.contains(&path.display().to_string()),
            "{what}: the error does not name {}:\n{err}",
            path.display()
        );
        assert!(
            err.contains(cause),
            "{what}: the error does not say {cause:?}:\n{err}"
        );
        assert!(!out.exists(), "{what}: a run directory was written");
        assert!(!bag.exists(), "{what}: a bag was written");
    }
}

#[test]
fn a_node_refuses_a_bad_parameter_file_by_name() {
    let dir = scratch("bad-files-node");
    let good =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_scripts/params/gate-precision.yaml");
    for (what, path, cause) in bad_files(&dir) {
        let bad = path.to_str().unwrap();
        // As the setting (the first file), and as a file of the node's own parameters.
        for args in [
            vec!["--ros-args", "--params-file", bad],
            vec![
                "--ros-args",
                "--params-file",
                good.to_str().unwrap(),
                "--params-file",
                bad,
            ],
        ] {
            let e = match shell::start(Role::Update, args.clone()) {
                Ok(_) => panic!("{what}: the update node started with {args:?}"),
                Err(e) => e.to_string(),
            };
            assert!(
                e.contains(bad),
                "{what}: {args:?}: the error does not name the file: {e}"
            );
            assert!(
                e.contains(cause),
                "{what}: {args:?}: the error does not say {cause:?}: {e}"
            );
        }
    }
}
