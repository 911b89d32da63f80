//! Q-table storage, greedy / ε-greedy choice and the schedules of the sampling methods.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A flat row-major `n_states × n_actions` table.
#[derive(Clone, Debug, PartialEq)]
pub struct QTable {
    pub n_states: usize,
    pub n_actions: usize,
    pub values: Vec<f64>,
}

impl QTable {
    pub fn new(n_states: usize, n_actions: usize, init: f64) -> QTable {
        QTable {
            n_states,
            n_actions,
            values: vec![init; n_states * n_actions],
        }
    }

    pub fn row(&self, s: usize) -> &[f64] {
        &self.values[s * self.n_actions..(s + 1) * self.n_actions]
    }

    pub fn get(&self, s: usize, a: usize) -> f64 {
        self.values[s * self.n_actions + a]
    }

    pub fn set(&mut self, s: usize, a: usize, v: f64) {
        self.values[s * self.n_actions + a] = v;
    }
}

/// The greedy rule is the policy's own (one rule for learning and executing).
pub use grid_policy::greedy_among;

/// max_a Q(s, a) over available actions; 0 when none (a terminal-like dead end).
pub fn max_among(row: &[f64], available: impl Fn(usize) -> bool) -> f64 {
    let mut m: Option<f64> = None;
    for (a, &v) in row.iter().enumerate() {
        if !v.is_nan() && available(a) && m.is_none_or(|x| v > x) {
            m = Some(v);
        }
    }
    m.unwrap_or(0.0)
}

/// ε-greedy: with probability ε a uniformly random available action, else greedy.
pub fn epsilon_greedy(
    row: &[f64],
    available: impl Fn(usize) -> bool + Copy,
    epsilon: f64,
    rng: &mut ChaCha8Rng,
) -> Option<usize> {
    if epsilon > 0.0 && rng.random::<f64>() < epsilon {
        let avail: Vec<usize> = (0..row.len()).filter(|&a| available(a)).collect();
        if avail.is_empty() {
            return None;
        }
        return Some(avail[rng.random_range(0..avail.len())]);
    }
    greedy_among(row, available)
}

/// Exploration rate as a function of the episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EpsilonSchedule {
    Constant(f64),
    /// From `start` to `end` linearly over `episodes`, then `end`.
    Linear {
        start: f64,
        end: f64,
        episodes: u64,
    },
    /// `max(end, start · decay^episode)`.
    Exponential {
        start: f64,
        end: f64,
        decay: f64,
    },
}

impl EpsilonSchedule {
    pub fn at(&self, episode: u64) -> f64 {
        match *self {
            EpsilonSchedule::Constant(e) => e,
            EpsilonSchedule::Linear {
                start,
                end,
                episodes,
            } => {
                if episodes == 0 || episode >= episodes {
                    end
                } else {
                    start + (end - start) * episode as f64 / episodes as f64
                }
            }
            EpsilonSchedule::Exponential { start, end, decay } => {
                (start * decay.powf(episode as f64)).max(end)
            }
        }
    }
}

/// Why a text is not an epsilon schedule; each message quotes the whole text.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ScheduleError {
    /// A rate that does not parse as a number.
    #[error("`{token}` is not a number in epsilon `{text}`")]
    NotANumber { token: String, text: String },
    /// A linear schedule's length that does not parse as an episode count.
    #[error("`{token}` is not an episode count in `{text}`")]
    NotAnEpisodeCount { token: String, text: String },
    /// Neither `E`, `linear:…` nor `exp:…`.
    #[error("epsilon `{text}`: use E, linear:START:END:EPISODES or exp:START:END:DECAY")]
    Form { text: String },
    /// A rate, end or decay outside [0, 1].
    #[error("epsilon `{text}`: rates must be in [0, 1]")]
    OutOfRange { text: String },
}

impl std::str::FromStr for EpsilonSchedule {
    type Err = ScheduleError;

    /// `0.1`, `linear:1.0:0.05:1000` or `exp:1.0:0.01:0.999`.
    fn from_str(s: &str) -> Result<EpsilonSchedule, ScheduleError> {
        let num = |t: &str| {
            t.parse::<f64>().map_err(|_| ScheduleError::NotANumber {
                token: t.to_owned(),
                text: s.to_owned(),
            })
        };
        let parts: Vec<&str> = s.split(':').collect();
        let sched = match parts.as_slice() {
            [e] => EpsilonSchedule::Constant(num(e)?),
            ["linear", a, b, n] => EpsilonSchedule::Linear {
                start: num(a)?,
                end: num(b)?,
                episodes: n.parse().map_err(|_| ScheduleError::NotAnEpisodeCount {
                    token: (*n).to_owned(),
                    text: s.to_owned(),
                })?,
            },
            ["exp", a, b, d] => EpsilonSchedule::Exponential {
                start: num(a)?,
                end: num(b)?,
                decay: num(d)?,
            },
            _ => {
                return Err(ScheduleError::Form { text: s.to_owned() });
            }
        };
        let ok = |e: f64| (0.0..=1.0).contains(&e);
        let valid = match sched {
            EpsilonSchedule::Constant(e) => ok(e),
            EpsilonSchedule::Linear { start, end, .. } => ok(start) && ok(end),
            EpsilonSchedule::Exponential { start, end, decay } => ok(start) && ok(end) && ok(decay),
        };
        if valid {
            Ok(sched)
        } else {
            Err(ScheduleError::OutOfRange { text: s.to_owned() })
        }
    }
}

/// Step size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Alpha {
    Constant(f64),
    /// 1 / n(s, a)^power: satisfies the Robbins–Monro conditions for 0.5 < power ≤ 1.
    Visits {
        power: f64,
    },
}

impl Alpha {
    pub fn at(&self, visits: u32) -> f64 {
        match *self {
            Alpha::Constant(a) => a,
            Alpha::Visits { power } => 1.0 / f64::from(visits.max(1)).powf(power),
        }
    }
}

/// The one-step Q update: Q ← Q + α (target − Q), with −∞ targets assigned directly
/// (−∞ − (−∞) would be NaN).
#[inline]
pub fn td_update(q: f64, target: f64, alpha: f64) -> f64 {
    if alpha >= 1.0 || target == f64::NEG_INFINITY {
        target
    } else if q == f64::NEG_INFINITY {
        q
    } else {
        q + alpha * (target - q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn greedy_skips_nan_and_breaks_ties_low() {
        assert_eq!(greedy_among(&[f64::NAN, 1.0, 1.0], |_| true), Some(1));
        assert_eq!(greedy_among(&[5.0, 1.0], |a| a == 1), Some(1));
        // −∞ is still chosen when nothing else is left (the faithful loop learns it).
        assert_eq!(
            greedy_among(&[f64::NEG_INFINITY, f64::NAN], |_| true),
            Some(0)
        );
        assert_eq!(greedy_among(&[f64::NAN], |_| true), None);
        assert_eq!(max_among(&[f64::NAN, -2.0, -1.0], |_| true), -1.0);
        assert_eq!(max_among(&[], |_| true), 0.0);
    }

    #[test]
    fn td_update_never_makes_nan_from_infinities() {
        // −∞ − (−∞) would be NaN: a −∞ target is assigned, a −∞ estimate stays.
        assert_eq!(
            td_update(f64::NEG_INFINITY, f64::NEG_INFINITY, 0.5),
            f64::NEG_INFINITY
        );
        assert_eq!(td_update(-3.0, f64::NEG_INFINITY, 0.5), f64::NEG_INFINITY);
        assert_eq!(td_update(f64::NEG_INFINITY, -1.0, 0.5), f64::NEG_INFINITY);
        // 2 + 0.5·(6 − 2) = 4; α = 1 assigns the target.
        assert_eq!(td_update(2.0, 6.0, 0.5), 4.0);
        assert_eq!(td_update(2.0, 6.0, 1.0), 6.0);
    }

    #[test]
    fn epsilon_schedules() {
        // Linear 1 → 0 over 10 episodes: episode 5 is halfway, 0.5; after the end, 0.
        let lin: EpsilonSchedule = "linear:1:0:10".parse().unwrap();
        assert_eq!(lin.at(5), 0.5);
        assert_eq!(lin.at(20), 0.0);
        // 1 · 0.5² = 0.25, floored at 0.3.
        let exp: EpsilonSchedule = "exp:1:0.3:0.5".parse().unwrap();
        assert_eq!(exp.at(1), 0.5);
        assert_eq!(exp.at(2), 0.3);
        assert_eq!("0.1".parse(), Ok(EpsilonSchedule::Constant(0.1)));
        let why = |s: &str| s.parse::<EpsilonSchedule>().unwrap_err().to_string();
        assert_eq!(why("1.5"), "epsilon `1.5`: rates must be in [0, 1]");
        assert_eq!(
            why("cosine:1"),
            "epsilon `cosine:1`: use E, linear:START:END:EPISODES or exp:START:END:DECAY"
        );
        assert_eq!(why("x"), "`x` is not a number in epsilon `x`");
        assert_eq!(
            why("linear:1:0:ten"),
            "`ten` is not an episode count in `linear:1:0:ten`"
        );
    }

    #[test]
    fn epsilon_greedy_is_greedy_at_zero_and_seeded() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(
            epsilon_greedy(&[0.0, 3.0, 1.0], |_| true, 0.0, &mut rng),
            Some(1)
        );
        let draw = |seed| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            (0..20)
                .map(|_| epsilon_greedy(&[0.0; 4], |_| true, 1.0, &mut r))
                .collect::<Vec<_>>()
        };
        assert_eq!(draw(3), draw(3));
        assert_eq!(Alpha::Visits { power: 1.0 }.at(4), 0.25);
    }
}
