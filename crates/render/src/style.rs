//! How an episode looks: canvas size, animation speed, colours.
use chrono_env::params::MAX_AGENTS;

use crate::error::RenderError;

/// A colour, 8 bits per channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// `#rrggbb`.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }

    /// Relative luminance in [0, 1] (Rec. 709 weights on the 8-bit values), to pick a legible
    /// text colour on a disc of this colour.
    pub fn luminance(self) -> f64 {
        (0.2126 * self.0 as f64 + 0.7152 * self.1 as f64 + 0.0722 * self.2 as f64) / 255.0
    }
}

/// Agent colours: Tableau 10 without its red, which marks collisions.
pub const PALETTE: [Rgb; MAX_AGENTS] = [
    Rgb(0x4e, 0x79, 0xa7),
    Rgb(0xf2, 0x8e, 0x2b),
    Rgb(0x59, 0xa1, 0x4f),
    Rgb(0xb0, 0x7a, 0xa1),
    Rgb(0x76, 0xb7, 0xb2),
    Rgb(0xed, 0xc9, 0x48),
    Rgb(0x9c, 0x75, 0x5f),
    Rgb(0xff, 0x9d, 0xa7),
];

/// Outline of an agent in collision.
pub const COLLISION: Rgb = Rgb(0xd6, 0x27, 0x28);
/// Dashed ring of an agent ahead of its precedent.
pub const VIOLATION: Rgb = Rgb(0x22, 0x22, 0x22);

/// Smallest and largest `size` accepted, px.
pub const SIZE_RANGE: std::ops::RangeInclusive<u32> = 160..=2000;

/// Drawing parameters. `Default` gives a 480 px world at 0.2 s per step.
#[derive(Debug, Clone, PartialEq)]
pub struct Style {
    /// Width of the canvas and side of the square world view, px; a header (title, step,
    /// return) and a legend are added above and below. Default 480, range 160..=2000.
    pub size: u32,
    /// Seconds each step is shown. Default 0.2 (the GIF rounds it to 1/100 s).
    pub step_seconds: f64,
    /// Extra seconds the last frame is held before the animation starts over. Default 1.0.
    pub end_pause_seconds: f64,
    /// Draw each agent's path so far. Default true.
    pub trails: bool,
    /// Colour of agent `i` (and of its landmark). Default [`PALETTE`].
    pub palette: [Rgb; MAX_AGENTS],
}

impl Default for Style {
    fn default() -> Self {
        Style { size: 480, step_seconds: 0.2, end_pause_seconds: 1.0, trails: true, palette: PALETTE }
    }
}

impl Style {
    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), RenderError> {
        if !SIZE_RANGE.contains(&self.size) {
            return Err(RenderError::Style {
                name: "size",
                value: self.size.to_string(),
                allowed: format!("must be between {} and {} px", SIZE_RANGE.start(), SIZE_RANGE.end()),
            });
        }
        if !(self.step_seconds.is_finite() && (0.01..=10.0).contains(&self.step_seconds)) {
            return Err(RenderError::Style {
                name: "step_seconds",
                value: self.step_seconds.to_string(),
                allowed: "must be between 0.01 and 10 s".into(),
            });
        }
        if !(self.end_pause_seconds.is_finite() && (0.0..=60.0).contains(&self.end_pause_seconds)) {
            return Err(RenderError::Style {
                name: "end_pause_seconds",
                value: self.end_pause_seconds.to_string(),
                allowed: "must be between 0 and 60 s".into(),
            });
        }
        Ok(())
    }
}
