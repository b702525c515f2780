//! Stability checks of a learned system: rollouts from many starts, each checked for reaching
//! x*, for a Lyapunov function V(x) = (y − y*)ᵀ K (y − y*), y = φ_1⁻¹(x), that falls at every
//! step, and for states that stay finite.

use serde::Serialize;

use crate::DsError;
use crate::ds::DiffeoDs;
use crate::rollout::{Rollout, RolloutConfig};

/// How one rollout ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind", content = "error")]
pub enum PathOutcome {
    /// Inside the stop radius around x* within the step budget.
    Converged,
    /// Still outside the stop radius after the last step.
    NotConverged,
    /// The rollout stopped with an error (the message, with its causes).
    Failed(String),
}

/// The check of one rollout.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathCheck {
    /// Start point x₀.
    pub start: Vec<f64>,
    /// How it ended.
    pub outcome: PathOutcome,
    /// Steps taken (0 for a failed rollout).
    pub steps: usize,
    /// ‖x_last − x*‖ (∞ for a failed rollout).
    pub final_distance: f64,
    /// V fell strictly at every step (vacuously true for a failed rollout).
    pub lyapunov_decreasing: bool,
    /// max over steps of V(xₖ₊₁) / V(xₖ) (< 1 when V decreases; 0 without a step).
    pub worst_lyapunov_ratio: f64,
    /// Every state finite (a non-finite state is also reported as a failure).
    pub finite: bool,
}

/// Rolls out from every start (n × d row-major), in lockstep batches of `chunk` starts, and
/// checks each path. A batch that fails is redone start by start, so an error is attributed to
/// its own start and the others are still checked. `config.stop_radius` sets the convergence
/// radius.
///
/// # Errors
/// Only for malformed input: `starts` not a multiple of d, `chunk` = 0, or a bad `config`.
/// A start whose rollout fails is a [`PathOutcome::Failed`] entry, not an error.
pub fn check_paths(
    ds: &DiffeoDs,
    starts: &[f64],
    config: &RolloutConfig,
    chunk: usize,
) -> Result<Vec<PathCheck>, DsError> {
    let d = ds.dim();
    crate::flow::check_batch(starts, d)?;
    if chunk == 0 {
        return Err(DsError::InvalidConfig("chunk must be at least 1".into()));
    }
    config.check()?;
    let mut out = Vec::with_capacity(starts.len() / d.max(1));
    for batch in starts.chunks(chunk * d) {
        match ds.rollouts(batch, config) {
            Ok(paths) => {
                for (x0, path) in batch.chunks_exact(d).zip(&paths) {
                    out.push(check_path(ds, x0, Ok(path)));
                }
            }
            Err(_) => {
                for x0 in batch.chunks_exact(d) {
                    out.push(check_path(ds, x0, ds.rollout(x0, config).as_ref()));
                }
            }
        }
    }
    Ok(out)
}

/// The message of an error followed by its causes, `": "`-separated.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cause = c.source();
    }
    s
}

fn check_path(ds: &DiffeoDs, x0: &[f64], path: Result<&Rollout, &DsError>) -> PathCheck {
    let failed = |msg: String| PathCheck {
        start: x0.to_vec(),
        outcome: PathOutcome::Failed(msg),
        steps: 0,
        final_distance: f64::INFINITY,
        lyapunov_decreasing: true,
        worst_lyapunov_ratio: 0.0,
        finite: true,
    };
    let path = match path {
        Ok(p) => p,
        Err(e) => return failed(error_chain(e)),
    };
    if !path.states.iter().all(|v| v.is_finite()) {
        return PathCheck {
            finite: false,
            ..failed("non-finite state in the rollout".into())
        };
    }
    let ys = match ds.flow().inverse_flow(&path.states) {
        Ok(y) => y,
        Err(e) => return failed(format!("V(x) along the path: {}", error_chain(&e))),
    };
    let d = ds.dim();
    let v: Vec<f64> = ys
        .chunks_exact(d)
        .map(|y| ds.latent().energy(y, ds.latent_target()))
        .collect();
    let mut decreasing = true;
    let mut worst: f64 = 0.0;
    for w in v.windows(2) {
        decreasing &= w[1] < w[0];
        worst = worst.max(if w[0] > 0.0 {
            w[1] / w[0]
        } else {
            f64::INFINITY
        });
    }
    let final_distance = path
        .last()
        .iter()
        .zip(ds.target())
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    PathCheck {
        start: x0.to_vec(),
        outcome: if path.reached_target {
            PathOutcome::Converged
        } else {
            PathOutcome::NotConverged
        },
        steps: path.len() - 1,
        final_distance,
        lyapunov_decreasing: decreasing,
        worst_lyapunov_ratio: worst,
        finite: true,
    }
}
