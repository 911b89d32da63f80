//! The PNG plots' common parts, in one DDS-free crate that the nodes which draw link
//! (`q_trainer`, `policy_executor`, the arm's examples) and the others do not (the sim no
//! longer links plotters through the arm model).
//!
//! | module | what |
//! | --- | --- |
//! | [`font`] | the bundled font, text sizes, label areas, axes, legends, map figures |
//! | [`curves`] | learning curves of win flags (the arm's, the trainer's arm task) |
//! | [`runs`] | learning runs against wall time: return and success per episode (online beside the model) |

pub mod curves;
pub mod font;
pub mod runs;

/// Drawing or writing a PNG failed.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {reason}")]
pub struct PlotError {
    /// Path of the image.
    pub path: String,
    /// What the drawing backend said.
    pub reason: String,
}
