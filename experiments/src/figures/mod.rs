//! The figures of an experiment, each a [`sprl_viz::Figure`] written as PNG and SVG.
//!
//! - [`curves`]: learning curves with 10-90 % quantile bands per algorithm (left panels of
//!   thesis figs. 5.2, 5.4, 5.6), also used for the entropy of the context distribution
//!   over iterations (right panel of fig. 5.4);
//! - [`context`]: the evolution of one run's context distribution as 3-sigma ellipses over
//!   the context box, the target dotted (right panels of figs. 5.2 and 5.6);
//! - [`trajectories`]: trajectories of final policies drawn into a [`scene::Scene`] of the
//!   environment (figs. 5.3, 5.7); the environment-specific drawing lives in [`gate`] and
//!   [`reacher`] only, selected by [`scene::scene_for`].

pub mod context;
pub mod curves;
pub mod gate;
pub mod reacher;
pub mod scene;
pub mod trajectories;

use plotters::style::RGBColor;

/// The viridis colour map at `t` in `[0, 1]` (dark violet to bright yellow), used for
/// "later iterations are brighter" (thesis fig. 5.2).
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 8] = [
        (68, 1, 84),
        (70, 50, 127),
        (54, 92, 141),
        (39, 127, 143),
        (31, 162, 136),
        (74, 194, 110),
        (160, 219, 57),
        (254, 232, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let lerp = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// `#rrggbb` of a colour, as the SVG backend writes it (for tests and legends).
pub fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// A range `[lo, hi]` padded by `pad` of its width; a degenerate range gets width 1.
pub fn padded(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let w = hi - lo;
    if w <= 0.0 {
        return (lo - 0.5, hi + 0.5);
    }
    (lo - pad * w, hi + pad * w)
}

#[cfg(test)]
pub(crate) mod svg_check {
    //! Inspecting written figures in tests: PNG signature and size, SVG elements.

    use std::collections::BTreeMap;
    use std::path::Path;

    /// Width and height of a PNG, after checking its signature and IHDR chunk.
    pub fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).expect("png readable");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR", "IHDR chunk first");
        let w = u32::from_be_bytes(bytes[16..20].try_into().expect("4 bytes"));
        let h = u32::from_be_bytes(bytes[20..24].try_into().expect("4 bytes"));
        assert!(
            bytes.ends_with(&[0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82]),
            "IEND"
        );
        (w, h)
    }

    /// The SVG text, checked to open with `<svg` and close with `</svg>`.
    pub fn svg_text(path: &Path) -> String {
        let text = std::fs::read_to_string(path).expect("svg readable");
        assert!(text.contains("<svg"), "svg root");
        assert!(text.trim_end().ends_with("</svg>"), "svg closed");
        text
    }

    /// How many `<tag` elements carry `attr="value"`, per value.
    pub fn count_by_attr(svg: &str, tag: &str, attr: &str) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for el in svg.split(&format!("<{tag} ")).skip(1) {
            let el = el.split('>').next().unwrap_or("");
            if let Some(rest) = el.split(&format!("{attr}=\"")).nth(1) {
                let v = rest.split('"').next().unwrap_or("").to_string();
                *counts.entry(v).or_insert(0) += 1;
            }
        }
        counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_middle() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(254, 232, 37));
        assert_eq!(viridis(2.0), RGBColor(254, 232, 37));
        // 0.5 lies halfway between stops 3 (39,127,143) and 4 (31,162,136).
        assert_eq!(viridis(0.5), RGBColor(35, 145, 140));
    }
}
