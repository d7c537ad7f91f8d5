//! The RIHS01 type hash every `sprl_msgs` type carries ([`sprl_msgs::SprlMessage::TYPE_HASH`],
//! computed at build time from its `.msg` file) is the one rosidl generated for the same file
//! in `.ci/test`'s colcon build of `msgs/` (`share/sprl_msgs/msg/<Type>.json`); the hashes of
//! the standard types the graph publishes (`sprl_msgs::foreign`, computed from their
//! definitions there) are those of the installed wheels (`share/<pkg>/msg/<Type>.json`).

#[path = "ros2_support/mod.rs"]
mod ros2;

use sprl_msgs::SprlMessage;
use sprl_msgs::msg::*;

fn check<T: SprlMessage>(name: &str) -> Option<String> {
    let rosidl = ros2::rosidl_type_hash(name);
    (T::TYPE_HASH != rosidl).then(|| format!("{name}: ours {} rosidl {rosidl}", T::TYPE_HASH))
}

#[test]
fn every_type_hash_is_rosidls() {
    let wrong: Vec<String> = [
        check::<ContextBatch>("ContextBatch"),
        check::<ContextDistribution>("ContextDistribution"),
        check::<EpisodeRequestBatch>("EpisodeRequestBatch"),
        check::<EpisodeResultBatch>("EpisodeResultBatch"),
        check::<EpisodeRetry>("EpisodeRetry"),
        check::<IterationSummary>("IterationSummary"),
        check::<Policy>("Policy"),
        check::<Weights>("Weights"),
    ]
    .into_iter()
    .flatten()
    .collect();
    assert!(wrong.is_empty(), "{wrong:#?}");
    // Every .msg file is checked above.
    let files = std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/msgs/msg"))
        .expect("msgs/msg")
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "msg"))
        })
        .count();
    assert_eq!(files, 8);
}

#[test]
fn the_standard_types_hash_as_the_installed_wheels() {
    let wrong: Vec<String> = sprl_msgs::foreign::definitions::DEFINITIONS
        .iter()
        .filter_map(|(name, _)| {
            let ours = sprl_msgs::foreign::definitions::type_hash(name).unwrap();
            let rosidl = ros2::rosidl_type_hash_of(name);
            (ours != rosidl).then(|| format!("{name}: ours {ours} rosidl {rosidl}"))
        })
        .collect();
    assert!(wrong.is_empty(), "{wrong:#?}");
}
