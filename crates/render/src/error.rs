//! Errors of the render crate: each message says what is wrong and where.

/// What can go wrong while recording or drawing an episode.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// An episode with no frame (the recorder saw no reset).
    #[error("the episode has no frame to draw")]
    Empty,
    /// A frame whose team size differs from the episode's task.
    #[error("frame {frame}: {got} agents, the task orders {expected}")]
    TeamSize {
        /// Index of the frame at fault.
        frame: usize,
        /// Agents in that frame.
        got: usize,
        /// Agents the task orders.
        expected: usize,
    },
    /// A position or the return is NaN or infinite.
    #[error("frame {frame} (step {step}): {what} is not finite")]
    NonFinite {
        /// Index of the frame at fault.
        frame: usize,
        /// Step number of that frame.
        step: usize,
        /// The value at fault, e.g. "agent 2 x".
        what: String,
    },
    /// A style value outside its range.
    #[error("style.{name} = {value}: {allowed}")]
    Style {
        /// The style field.
        name: &'static str,
        /// The value given, as text.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The embedded font could not be parsed (GIF text).
    #[error("the embedded DejaVu Sans font could not be loaded")]
    Font,
    /// Drawing into the frame buffer failed.
    #[error("drawing frame {frame}: {message}")]
    Draw {
        /// Index of the frame being drawn.
        frame: usize,
        /// The backend's message.
        message: String,
    },
    /// GIF encoding failed.
    #[error("encoding the GIF: {0}")]
    Gif(#[from] gif::EncodingError),
    /// Writing the output file failed (the message names the file and the step).
    #[error("{0}")]
    Write(chrono_files::Error),
}
