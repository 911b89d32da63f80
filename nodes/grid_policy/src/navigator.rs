//! Task 3 with options (seed 002 §5.2.2): "go to goal", "avoid obstacle" and "follow the
//! wall" as macro-actions. The learned part is the choice of wall-following side at each
//! hit point, from a local sonar state ([`decision_state`]); the options themselves are
//! fixed behaviours, so the executor runs exactly what the trainer simulated.
//!
//! - **Go to goal**: step to the free neighbour that most reduces the octile distance to
//!   the goal (diagonals only without corner cutting, as in `gridmap::GridMap::move_allowed`).
//! - **Avoid obstacle / hit point**: when no neighbour reduces the distance, turn so the
//!   blocking obstacle is on the chosen hand.
//! - **Follow the wall** (left or right hand, 4-connected): keep the wall on that hand
//!   until a cell strictly closer to the goal than the hit point offers a descent again
//!   (a distance-based leave rule as in the Bug family, so hit distances strictly decrease
//!   and the navigator cannot loop between obstacles); coming back to the hit point in the
//!   same direction means the obstacle encloses the goal or the robot.

use gridmap::{Cell, NEIGHBOURS_8};

use crate::encoding::Action;

/// Option index: follow the wall with the obstacle on the left hand.
pub const FOLLOW_LEFT: usize = 0;
/// Option index: follow the wall with the obstacle on the right hand.
pub const FOLLOW_RIGHT: usize = 1;
/// Number of options chosen between (follow left / follow right).
pub const N_OPTIONS: usize = 2;

/// The options the policy chooses between at a hit point.
pub fn option_actions() -> Vec<Action> {
    vec![
        Action::option("follow_wall_left"),
        Action::option("follow_wall_right"),
    ]
}

/// Occupancy of the 8 neighbours, `true` = obstacle (or off the map), in the order of
/// `gridmap::NEIGHBOURS_8` (N, NE, E, SE, S, SW, W, NW).
pub type Neighbourhood = [bool; 8];

/// How far the navigator looks at a hit point [cells] (3 m of 0.5 m cells: well inside
/// the P3-DX sonar's 5 m range).
pub const SENSE_RADIUS_CELLS: i32 = 6;

/// What the robot senses: `occupied(Δm, Δn)` for offsets up to [`SENSE_RADIUS_CELLS`]
/// from its cell (the executor answers from its sonar returns, training from the map).
pub type Sensor<'a> = dyn Fn(i32, i32) -> bool + 'a;

/// The 8-neighbourhood from a sensor.
pub fn neighbourhood(occupied: &Sensor<'_>) -> Neighbourhood {
    let mut nb = [false; 8];
    for (k, &(dm, dn)) in NEIGHBOURS_8.iter().enumerate() {
        nb[k] = occupied(dm, dn);
    }
    nb
}

/// The 8-neighbourhood of `c` read from a known map (training, evaluation, tests).
pub fn neighbourhood_from_map(map: &gridmap::GridMap, c: Cell) -> Neighbourhood {
    neighbourhood(&|dm, dn| map.is_occupied(c.offset(dm, dn)))
}

/// Whether move k of `NEIGHBOURS_8` is allowed: free target, and for a diagonal both
/// orthogonal neighbours free (no corner cutting).
pub fn move_allowed(nb: &Neighbourhood, k: usize) -> bool {
    !nb[k] && (k.is_multiple_of(2) || (!nb[(k + 7) % 8] && !nb[(k + 1) % 8]))
}

/// Octile distance in cells: max + (√2 − 1)·min.
pub fn octile_cells(dm: i32, dn: i32) -> f64 {
    let (a, b) = (dm.unsigned_abs(), dn.unsigned_abs());
    f64::from(a.max(b)) + (std::f64::consts::SQRT_2 - 1.0) * f64::from(a.min(b))
}

/// Direction of the goal as one of 8 sectors of 45°, 0 = north, clockwise
/// (north = −m, east = +n); 0 for the goal cell itself.
pub fn goal_octant(current: Cell, goal: Cell) -> usize {
    let east = f64::from(goal.n - current.n);
    let north = f64::from(current.m - goal.m);
    let bearing_deg = east.atan2(north).to_degrees();
    (((bearing_deg + 22.5).rem_euclid(360.0) / 45.0) as usize) % 8
}

/// Extent classes: 1…[`SENSE_RADIUS_CELLS`] = the blocking obstacle ends that many cells
/// to the side, `SENSE_RADIUS_CELLS + 1` = it goes on beyond the sensed range or the side
/// itself is walled.
const EXTENT_CLASSES: usize = SENSE_RADIUS_CELLS as usize + 1;
/// Goal-offset classes across the blocked direction (see [`decision_state`]).
const ACROSS_CLASSES: usize = 5;
/// Look-ahead classes (see [`lookahead_class`]).
const LOOKAHEAD_CLASSES: usize = 3;
/// Rows of the options Q-table.
pub const N_DECISION_STATES: usize =
    LOOKAHEAD_CLASSES * ACROSS_CLASSES * EXTENT_CLASSES * EXTENT_CLASSES;
/// Moves of one imagined roll-out at a hit point.
pub const LOOKAHEAD_STEPS: usize = 4 * SENSE_RADIUS_CELLS as usize;

const HEADINGS: [(i32, i32); 4] = [(-1, 0), (0, 1), (1, 0), (0, -1)];

/// How many cells along `side` the obstacle blocking `toward` extends, as sensed.
fn extent(occupied: &Sensor<'_>, toward: usize, side: usize) -> usize {
    let (gm, gn) = HEADINGS[toward];
    let (pm, pn) = HEADINGS[side];
    for k in 1..=SENSE_RADIUS_CELLS {
        if occupied(k * pm, k * pn) {
            return EXTENT_CLASSES - 1;
        }
        if !occupied(k * pm + gm, k * pn + gn) {
            return k as usize - 1;
        }
    }
    EXTENT_CLASSES - 1
}

/// The lecture's SimQ for an option, on the sensed neighbourhood only: drive the navigator
/// with `side` from the hit point in imagination (cells beyond the sensed radius assumed
/// free) until it leaves the sensed disc, reaches the goal or has made
/// [`LOOKAHEAD_STEPS`] moves; the cost is the imagined length plus the octile distance
/// left to the goal, in cells.
pub fn imagined_cost(current: Cell, goal: Cell, occupied: &Sensor<'_>, side: usize) -> f64 {
    let mut nav = Navigator::new();
    let (mut dm0, mut dn0) = (0i32, 0i32);
    let mut length = 0.0;
    let r = SENSE_RADIUS_CELLS;
    for _ in 0..LOOKAHEAD_STEPS {
        let here = current.offset(dm0, dn0);
        let sensed = |dm: i32, dn: i32| {
            let (a, b) = (dm0 + dm, dn0 + dn);
            a.abs() <= r && b.abs() <= r && occupied(a, b)
        };
        match nav.advance(here, goal, &sensed, &mut |_| side, false) {
            NavOutcome::Move { dm, dn, .. } => {
                length += if dm != 0 && dn != 0 {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                dm0 += dm;
                dn0 += dn;
                if dm0.abs() >= r || dn0.abs() >= r {
                    break;
                }
            }
            NavOutcome::Reached => break,
            NavOutcome::Stuck(_) => return f64::INFINITY,
        }
    }
    let end = current.offset(dm0, dn0);
    length + octile_cells(goal.m - end.m, goal.n - end.n)
}

/// 0: the imagined FOLLOW_LEFT roll-out is more than a cell cheaper, 2: FOLLOW_RIGHT is,
/// 1: within a cell of each other.
pub fn lookahead_class(current: Cell, goal: Cell, occupied: &Sensor<'_>) -> usize {
    let left = imagined_cost(current, goal, occupied, FOLLOW_LEFT);
    let right = imagined_cost(current, goal, occupied, FOLLOW_RIGHT);
    if left < right - 1.0 {
        0
    } else if right < left - 1.0 {
        2
    } else {
        1
    }
}

/// Decision state at a hit point (the "richer sonar state"): the look-ahead class of the
/// two options on the sensed map ([`lookahead_class`]), and, with `toward` the blocked
/// heading to the goal, the obstacle's sensed extent to the right of it (the way
/// FOLLOW_LEFT goes) and to the left (FOLLOW_RIGHT), and the goal's offset across the
/// blocked heading in 5 classes (far left, left, ahead, right, far right; "far" when the
/// sideways offset exceeds half the forward one).
pub fn decision_state(current: Cell, goal: Cell, occupied: &Sensor<'_>) -> usize {
    let toward = major_heading(current, goal);
    let right = (toward + 1) % 4;
    let left = (toward + 3) % 4;
    let (dm, dn) = (goal.m - current.m, goal.n - current.n);
    let (gm, gn) = HEADINGS[toward];
    let (rm, rn) = HEADINGS[right];
    let ahead = dm * gm + dn * gn;
    let across = dm * rm + dn * rn;
    let class = match across {
        0 => 2,
        a if a > 0 => {
            if 2 * a > ahead {
                4
            } else {
                3
            }
        }
        a => {
            if -2 * a > ahead {
                0
            } else {
                1
            }
        }
    };
    let local = (class * EXTENT_CLASSES + extent(occupied, toward, right)) * EXTENT_CLASSES
        + extent(occupied, toward, left);
    lookahead_class(current, goal, occupied) * ACROSS_CLASSES * EXTENT_CLASSES * EXTENT_CLASSES
        + local
}

/// The allowed neighbour index that most reduces the octile distance to the goal
/// (ties: smaller Euclidean distance, then lower index).
pub fn best_descent(current: Cell, goal: Cell, nb: &Neighbourhood) -> Option<usize> {
    let here = octile_cells(goal.m - current.m, goal.n - current.n);
    let mut best: Option<(f64, i32, usize)> = None;
    for (k, &(dm, dn)) in NEIGHBOURS_8.iter().enumerate() {
        if !move_allowed(nb, k) {
            continue;
        }
        let (rm, rn) = (goal.m - current.m - dm, goal.n - current.n - dn);
        let h = octile_cells(rm, rn);
        if h >= here - 1e-9 {
            continue;
        }
        let e2 = rm * rm + rn * rn;
        let better =
            best.is_none_or(|(bh, be2, _)| h < bh - 1e-12 || ((h - bh).abs() <= 1e-12 && e2 < be2));
        if better {
            best = Some((h, e2, k));
        }
    }
    best.map(|(_, _, k)| k)
}

/// Heading of the 4-connected wall follower: 0 = N, 1 = E, 2 = S, 3 = W.
fn heading_to_neighbour(h: usize) -> usize {
    2 * h
}

/// One decision of the navigator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NavOutcome {
    /// Move to the neighbour (Δm, Δn); `decision` is `Some((state, option))` when an
    /// option was chosen at this step (a hit point).
    Move {
        dm: i32,
        dn: i32,
        decision: Option<(usize, usize)>,
    },
    /// The current cell is the goal.
    Reached,
    /// No way on: the robot is walled in, or it circled the obstacle it hit.
    Stuck(&'static str),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    GoToGoal,
    Follow {
        side: usize,
        heading: usize,
        hit_cell: Cell,
        hit_octile: f64,
        first_heading: Option<usize>,
    },
}

/// The options executor's memory (which option runs, and its hit point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Navigator {
    mode: Mode,
}

impl Default for Navigator {
    fn default() -> Self {
        Navigator::new()
    }
}

impl Navigator {
    pub fn new() -> Navigator {
        Navigator {
            mode: Mode::GoToGoal,
        }
    }

    /// Whether a wall-following option is running.
    pub fn following(&self) -> bool {
        matches!(self.mode, Mode::Follow { .. })
    }

    /// Next primitive move from `current` towards `goal`; `choose(state)` returns the
    /// option (FOLLOW_LEFT / FOLLOW_RIGHT) at a hit point — greedy on the policy for the
    /// executor, ε-greedy for the trainer.
    pub fn step(
        &mut self,
        current: Cell,
        goal: Cell,
        occupied: &Sensor<'_>,
        choose: &mut dyn FnMut(usize) -> usize,
    ) -> NavOutcome {
        self.advance(current, goal, occupied, choose, true)
    }

    /// `step`, with the decision state computed only when `with_state` (the imagined
    /// roll-outs that compute it must not recurse into it; they get state 0).
    fn advance(
        &mut self,
        current: Cell,
        goal: Cell,
        occupied: &Sensor<'_>,
        choose: &mut dyn FnMut(usize) -> usize,
        with_state: bool,
    ) -> NavOutcome {
        let nb = &neighbourhood(occupied);
        if current == goal {
            return NavOutcome::Reached;
        }
        let mut decision = None;
        // At most: leave a follow → go to goal → hit again → follow.
        for _ in 0..3 {
            match self.mode {
                Mode::GoToGoal => {
                    if let Some(k) = best_descent(current, goal, nb) {
                        let (dm, dn) = NEIGHBOURS_8[k];
                        return NavOutcome::Move { dm, dn, decision };
                    }
                    let state = if with_state {
                        decision_state(current, goal, occupied)
                    } else {
                        0
                    };
                    let side = if choose(state) == FOLLOW_RIGHT {
                        FOLLOW_RIGHT
                    } else {
                        FOLLOW_LEFT
                    };
                    decision = Some((state, side));
                    let toward = major_heading(current, goal);
                    // Turn so that the blocking obstacle is on the chosen hand.
                    let heading = if side == FOLLOW_LEFT {
                        (toward + 1) % 4
                    } else {
                        (toward + 3) % 4
                    };
                    let hit_octile = octile_cells(goal.m - current.m, goal.n - current.n);
                    self.mode = Mode::Follow {
                        side,
                        heading,
                        hit_cell: current,
                        hit_octile,
                        first_heading: None,
                    };
                }
                Mode::Follow {
                    side,
                    heading,
                    hit_cell,
                    hit_octile,
                    first_heading,
                } => {
                    let here = octile_cells(goal.m - current.m, goal.n - current.n);
                    if first_heading.is_some()
                        && here < hit_octile - 1e-9
                        && best_descent(current, goal, nb).is_some()
                    {
                        self.mode = Mode::GoToGoal;
                        continue;
                    }
                    // Left hand: try left, straight, right, back; right hand mirrored.
                    let turns: [usize; 4] = if side == FOLLOW_LEFT {
                        [3, 0, 1, 2]
                    } else {
                        [1, 0, 3, 2]
                    };
                    let Some(next) = turns
                        .iter()
                        .map(|t| (heading + t) % 4)
                        .find(|&h| !nb[heading_to_neighbour(h)])
                    else {
                        return NavOutcome::Stuck("walled in: all four neighbours are blocked");
                    };
                    if current == hit_cell && first_heading == Some(next) {
                        return NavOutcome::Stuck(
                            "circled the obstacle without getting closer to the goal",
                        );
                    }
                    self.mode = Mode::Follow {
                        side,
                        heading: next,
                        hit_cell,
                        hit_octile,
                        first_heading: first_heading.or(Some(next)),
                    };
                    let (dm, dn) = NEIGHBOURS_8[heading_to_neighbour(next)];
                    return NavOutcome::Move { dm, dn, decision };
                }
            }
        }
        NavOutcome::Stuck("no option applies")
    }
}

/// The 4-connected heading along the larger component of the goal offset.
fn major_heading(current: Cell, goal: Cell) -> usize {
    let (dm, dn) = (goal.m - current.m, goal.n - current.n);
    if dm.abs() >= dn.abs() {
        if dm < 0 { 0 } else { 2 }
    } else if dn > 0 {
        1
    } else {
        3
    }
}
