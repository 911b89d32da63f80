//! The learned arm policy: what `q_trainer train --task arm` writes and `policy_executor`
//! (arm mode) reads and runs greedily. Runs without the training stack (STYLE.md,
//! border/rurel): tile coder + weights + the episode settings + the arm's identity.
//!
//! File format: JSON, versioned and self-describing (DESIGN.md, "Policy file"); the weights
//! are stored sparse and compact (only non-zero weights, see `codec`) with an FNV-1a
//! checksum, so a truncated or edited
//! file is refused with the reason.

use std::path::Path;

use msgs::{Float64MultiArray, JointState, PointStamped};
use serde::{Deserialize, Serialize};

use crate::codec;
use crate::env::{
    ACTION_NAMES, ArmEnv, ArmObservation, EnvConfig, Goal, NUM_ACTIONS, Outcome, apply_action,
};
use crate::learner::{QFunction, STATE_ENCODING, argmax};
use crate::params::fnv1a64;
use crate::sim::{positions_from_joint_state, velocity_msg};
use crate::tiles::TileCoder;
use crate::{ArmError, ArmParams};

/// `format` field of every arm policy file.
pub const POLICY_FORMAT: &str = "pioneer-rl/arm-policy";
/// Current format version.
pub const POLICY_FORMAT_VERSION: u32 = 1;

/// How the policy was trained (deterministic fields only, so the same seed gives the same
/// file byte for byte).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingStats {
    /// Training seed.
    pub seed: u64,
    /// Training episodes.
    pub episodes: u32,
    /// Agent steps in training.
    pub steps: u64,
    /// Wins / episodes over the last 100 training episodes (with exploration).
    pub final_success_rate: f64,
    /// α.
    pub alpha: f64,
    /// ε at the start.
    pub epsilon_start: f64,
    /// ε at the end.
    pub epsilon_end: f64,
    /// Where it learned: absent for the arm model in process; `online` for the sim's arm
    /// through DDS (`q_trainer train --task arm --online`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<String>,
}

/// A greedy tile-coded Q policy for the arm.
#[derive(Clone, PartialEq)]
pub struct ArmPolicy {
    arm_params: ArmParams,
    env: EnvConfig,
    gamma: f64,
    coder: TileCoder,
    weights: Vec<f32>,
    training: TrainingStats,
}

impl std::fmt::Debug for ArmPolicy {
    // The weight table has millions of entries: show its size, not its contents.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmPolicy")
            .field("goal", &self.env.goal)
            .field("arm_params_fingerprint", &self.arm_params.fingerprint())
            .field("num_tilings", &self.coder.num_tilings)
            .field("weights", &self.weights.len())
            .field(
                "nonzero_weights",
                &self.weights.iter().filter(|w| **w != 0.0).count(),
            )
            .field("training", &self.training)
            .finish()
    }
}

/// Encoding name of [`SparseWeights::data`].
const WEIGHTS_ENCODING: &str = "sparse: LEB128 index gap + f32 LE per non-zero weight, base64";

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SparseWeights {
    /// Table size: tiles × actions (tile-major).
    len: usize,
    /// Non-zero entries in `data`.
    nonzero: usize,
    encoding: String,
    /// FNV-1a 64 of the decoded bytes.
    checksum: String,
    data: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PolicyFile {
    format: String,
    format_version: u32,
    task: String,
    goal: Goal,
    state_encoding: String,
    actions: Vec<String>,
    gamma: f64,
    arm_params_fingerprint: String,
    arm_params: ArmParams,
    env: EnvConfig,
    tiling: TileCoder,
    training: TrainingStats,
    weights: SparseWeights,
}

impl ArmPolicy {
    pub(crate) fn new(
        arm_params: ArmParams,
        env: EnvConfig,
        gamma: f64,
        coder: TileCoder,
        weights: Vec<f32>,
        training: TrainingStats,
    ) -> Self {
        ArmPolicy {
            arm_params,
            env,
            gamma,
            coder,
            weights,
            training,
        }
    }

    /// The tile coder and the weights (for [`crate::Learner::from_policy`]).
    pub(crate) fn q_parts(&self) -> (&TileCoder, &[f32], f64) {
        (&self.coder, &self.weights, self.gamma)
    }

    /// The same policy with its training `mode` set (see [`TrainingStats::mode`]).
    pub fn with_training_mode(mut self, mode: Option<&str>) -> Self {
        self.training.mode = mode.map(str::to_owned);
        self
    }

    /// The greedy action for `obs` (ties to the lowest index).
    pub fn act(&self, obs: &ArmObservation) -> usize {
        let q_fn = QFunction {
            coder: &self.coder,
            weights: &self.weights,
        };
        let mut tiles = vec![0usize; self.coder.num_tilings];
        q_fn.tiles(obs, &mut tiles);
        argmax(&q_fn.values(&tiles))
    }

    /// The goal the policy was trained for.
    pub fn goal(&self) -> Goal {
        self.env.goal
    }

    /// The arm it was trained on.
    pub fn arm_params(&self) -> &ArmParams {
        &self.arm_params
    }

    /// The episode settings (Δ, clamp, action period, timeout).
    pub fn env_config(&self) -> &EnvConfig {
        &self.env
    }

    /// Training statistics.
    pub fn training(&self) -> &TrainingStats {
        &self.training
    }

    /// The file's JSON text.
    pub fn to_json(&self) -> String {
        let (bytes, nonzero) = codec::encode_sparse(&self.weights);
        let file = PolicyFile {
            format: POLICY_FORMAT.to_owned(),
            format_version: POLICY_FORMAT_VERSION,
            task: "arm".to_owned(),
            goal: self.env.goal,
            state_encoding: STATE_ENCODING.to_owned(),
            actions: ACTION_NAMES.iter().map(|s| (*s).to_owned()).collect(),
            gamma: self.gamma,
            arm_params_fingerprint: self.arm_params.fingerprint(),
            arm_params: self.arm_params.clone(),
            env: self.env,
            tiling: self.coder.clone(),
            training: self.training.clone(),
            weights: SparseWeights {
                len: self.weights.len(),
                nonzero,
                encoding: WEIGHTS_ENCODING.to_owned(),
                checksum: format!("{:016x}", fnv1a64(&bytes)),
                data: codec::base64_encode(&bytes),
            },
        };
        serde_json::to_string(&file).unwrap_or_default()
    }

    /// Writes the policy file.
    pub fn save(&self, path: &Path) -> Result<(), ArmError> {
        std::fs::write(path, self.to_json()).map_err(|error| ArmError::Io {
            path: path.display().to_string(),
            error,
        })
    }

    /// Reads a policy file, refusing a truncated, malformed or foreign one with the reason.
    pub fn load(path: &Path) -> Result<Self, ArmError> {
        let text = std::fs::read_to_string(path).map_err(|error| ArmError::Io {
            path: path.display().to_string(),
            error,
        })?;
        Self::from_json(&text, &path.display().to_string())
    }

    /// Parses policy-file text; `path` names it in errors.
    pub fn from_json(text: &str, path: &str) -> Result<Self, ArmError> {
        let refuse = |reason: String| ArmError::PolicyFile {
            path: path.to_owned(),
            reason,
        };
        // Check the header first, so a foreign or newer file is named as such rather than as
        // a schema error.
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            if e.is_eof() {
                refuse(format!(
                    "truncated (the JSON ends early, at line {} column {})",
                    e.line(),
                    e.column()
                ))
            } else {
                refuse(format!("not a policy file (malformed JSON: {e})"))
            }
        })?;
        let format = value.get("format").and_then(|v| v.as_str()).unwrap_or("");
        if format != POLICY_FORMAT {
            return Err(refuse(format!(
                "format is {format:?}, expected {POLICY_FORMAT:?}"
            )));
        }
        let version = value.get("format_version").and_then(|v| v.as_u64());
        if version != Some(u64::from(POLICY_FORMAT_VERSION)) {
            return Err(refuse(format!(
                "format version {version:?}, this build reads version {POLICY_FORMAT_VERSION}"
            )));
        }
        let task = value.get("task").and_then(|v| v.as_str()).unwrap_or("");
        if task != "arm" {
            return Err(refuse(format!("task is {task:?}, expected \"arm\"")));
        }
        let file: PolicyFile =
            serde_json::from_value(value).map_err(|e| refuse(format!("bad field: {e}")))?;
        if file.state_encoding != STATE_ENCODING {
            return Err(refuse(format!(
                "state encoding {:?}, this build uses {STATE_ENCODING:?}",
                file.state_encoding
            )));
        }
        if file.actions != ACTION_NAMES {
            return Err(refuse(format!(
                "actions {:?}, expected {ACTION_NAMES:?}",
                file.actions
            )));
        }
        if file.arm_params_fingerprint != file.arm_params.fingerprint() {
            return Err(refuse(
                "arm_params do not match their fingerprint (edited file?)".to_owned(),
            ));
        }
        if file.goal != file.env.goal {
            return Err(refuse("goal and env.goal disagree".to_owned()));
        }
        file.tiling.check().map_err(|e| refuse(e.to_string()))?;
        if file.tiling.tile_widths.len() != crate::learner::STATE_DIM {
            return Err(refuse(
                "tiling dimension does not match the state encoding".to_owned(),
            ));
        }
        let w = file.weights;
        let expected_len = file.tiling.memory_size() * NUM_ACTIONS;
        if w.len != expected_len {
            return Err(refuse(format!(
                "{} weights for a tiling of {expected_len}",
                w.len
            )));
        }
        if w.encoding != WEIGHTS_ENCODING {
            return Err(refuse(format!(
                "weights encoding {:?}, expected {WEIGHTS_ENCODING:?}",
                w.encoding
            )));
        }
        let bytes = codec::base64_decode(&w.data)
            .ok_or_else(|| refuse("weight data is not valid base64 (cut or edited)".to_owned()))?;
        if format!("{:016x}", fnv1a64(&bytes)) != w.checksum {
            return Err(refuse(
                "weight checksum mismatch (corrupted or edited)".to_owned(),
            ));
        }
        let weights = codec::decode_sparse(&bytes, expected_len, w.nonzero)
            .map_err(|e| refuse(format!("weights: {e}")))?;
        file.arm_params
            .validate()
            .map_err(|e| refuse(format!("arm params: {e}")))?;
        file.env
            .validate(&file.arm_params)
            .map_err(|e| refuse(format!("env config: {e}")))?;
        Ok(ArmPolicy {
            arm_params: file.arm_params,
            env: file.env,
            gamma: file.gamma,
            coder: file.tiling,
            weights,
            training: file.training,
        })
    }

    /// Refuses the policy if it was trained for another goal or another arm (geometry,
    /// limits, object size) than the run's `params` and `goal`, naming what differs. Where
    /// the object is placed may differ.
    pub fn check_matches(&self, params: &ArmParams, goal: Option<Goal>) -> Result<(), ArmError> {
        if let Some(g) = goal
            && g != self.env.goal
        {
            return Err(ArmError::Mismatch(format!(
                "trained for goal {}, this run is for goal {}",
                self.env.goal.as_str(),
                g.as_str()
            )));
        }
        let diff = self.arm_params.differing_shape_keys(params);
        if !diff.is_empty() {
            return Err(ArmError::Mismatch(format!(
                "trained on another arm: {}",
                diff.join(", ")
            )));
        }
        Ok(())
    }
}

/// The executor's side of the draft's loop: holds the listing's `vel[]`, and once per
/// `action_period_s` turns the latest joint states and target into a velocity command.
#[derive(Clone, Debug)]
pub struct PolicyRunner {
    policy: ArmPolicy,
    vel_radps: [f64; 3],
}

impl PolicyRunner {
    /// A runner at rest.
    pub fn new(policy: ArmPolicy) -> Self {
        PolicyRunner {
            policy,
            vel_radps: [0.0; 3],
        }
    }

    /// New episode (after `/sim/reset`): commanded velocities back to zero.
    pub fn reset(&mut self) {
        self.vel_radps = [0.0; 3];
    }

    /// The policy.
    pub fn policy(&self) -> &ArmPolicy {
        &self.policy
    }

    /// One decision from joint angles [rad] and the object centroid [m]; returns the joint
    /// velocities to command [rad/s] until the next decision.
    pub fn decide(
        &mut self,
        joint_positions_rad: [f64; 3],
        object_position_m: [f64; 3],
    ) -> [f64; 3] {
        let obs = ArmObservation {
            joint_positions_rad,
            joint_velocities_radps: self.vel_radps,
            object_position_m,
        };
        let action = self.policy.act(&obs);
        apply_action(&mut self.vel_radps, action, &self.policy.env);
        self.vel_radps
    }

    /// [`PolicyRunner::decide`] on the wire types: `/arm/joint_states` + `/arm/target` →
    /// `/arm/joint_velocity_cmd`.
    pub fn decide_msgs(
        &mut self,
        joint_states: &JointState,
        target: &PointStamped,
    ) -> Result<Float64MultiArray, ArmError> {
        let q = positions_from_joint_state(joint_states)?;
        let p = target.point;
        Ok(velocity_msg(self.decide(q, [p.x, p.y, p.z])))
    }
}

/// Greedy evaluation result.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Episodes run.
    pub episodes: u32,
    /// Wins.
    pub wins: u32,
    /// wins / episodes (the course project's "accuracy").
    pub accuracy: f64,
    /// Ground-contact losses.
    pub ground: u32,
    /// Link-touch losses (gripper goal).
    pub link_touch: u32,
    /// Timeouts.
    pub timeout: u32,
    /// Mean agent steps per episode.
    pub mean_steps: f64,
}

impl EvalReport {
    /// Episodes lost by a collision (ground, or a link touching the object in gripper mode)
    /// per episode.
    pub fn collision_rate(&self) -> f64 {
        f64::from(self.ground + self.link_touch) / f64::from(self.episodes.max(1))
    }

    /// The `q_trainer evaluate --format json` object of DESIGN.md; `path_length_ratio` is a
    /// navigation figure and `null` for the arm.
    pub fn design_json(&self) -> serde_json::Value {
        serde_json::json!({
            "episodes": self.episodes,
            "success_rate": self.accuracy,
            "collision_rate": self.collision_rate(),
            "path_length_ratio": serde_json::Value::Null,
        })
    }
}

/// The outcome of each of `episodes` greedy episodes (object placements from `seed`) on the
/// arm the policy was trained on, in order.
pub fn evaluate_outcomes(
    policy: &ArmPolicy,
    episodes: u32,
    seed: u64,
) -> Result<Vec<(Outcome, u32)>, ArmError> {
    rollout_outcomes(
        |obs| policy.act(obs),
        &policy.arm_params,
        policy.env,
        episodes,
        seed,
    )
}

/// Outcome and length of `episodes` episodes of any deterministic controller `act` on
/// `params` / `env` (object placements from `seed`).
pub fn rollout_outcomes(
    act: impl Fn(&ArmObservation) -> usize,
    params: &ArmParams,
    env: EnvConfig,
    episodes: u32,
    seed: u64,
) -> Result<Vec<(Outcome, u32)>, ArmError> {
    let mut env = ArmEnv::new(params.clone(), env, seed)?;
    let mut out = Vec::with_capacity(episodes as usize);
    for _ in 0..episodes {
        let mut obs = env.reset();
        let mut steps = 0;
        loop {
            let r = env.step(act(&obs));
            steps += 1;
            obs = r.obs;
            if r.done {
                out.push((r.outcome, steps));
                break;
            }
        }
    }
    Ok(out)
}

impl EvalReport {
    /// Counts of a list of outcomes.
    pub fn from_outcomes(outcomes: &[(Outcome, u32)]) -> Self {
        let episodes = outcomes.len() as u32;
        let count = |o: Outcome| outcomes.iter().filter(|(x, _)| *x == o).count() as u32;
        let steps: u64 = outcomes.iter().map(|(_, s)| u64::from(*s)).sum();
        let wins = count(Outcome::Win);
        let per = |x: f64| {
            if episodes > 0 {
                x / f64::from(episodes)
            } else {
                0.0
            }
        };
        EvalReport {
            episodes,
            wins,
            accuracy: per(f64::from(wins)),
            ground: count(Outcome::Ground),
            link_touch: count(Outcome::LinkTouch),
            timeout: count(Outcome::Timeout),
            mean_steps: per(steps as f64),
        }
    }
}

/// Runs the greedy policy for `episodes` fresh episodes (object placements from `seed`) on
/// the arm it was trained on, counting from the first episode.
pub fn evaluate(policy: &ArmPolicy, episodes: u32, seed: u64) -> Result<EvalReport, ArmError> {
    Ok(EvalReport::from_outcomes(&evaluate_outcomes(
        policy, episodes, seed,
    )?))
}
