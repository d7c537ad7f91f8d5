//! `sensor_msgs`: the one type a marker references (its texture).

use serde::{Deserialize, Serialize};

use super::std_msgs::Header;

/// `sensor_msgs/msg/CompressedImage`: an encoded image (a marker's texture; empty here).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CompressedImage {
    /// When and where the image was taken.
    pub header: Header,
    /// The encoding (`jpeg`, `png`, ...).
    pub format: String,
    /// The encoded bytes.
    pub data: Vec<u8>,
}
