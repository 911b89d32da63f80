//! The one place where grid cells and metres are converted (DESIGN.md, "Frames and units").
//!
//! Convention: the `map` frame origin is the centre of the arena for maps built in code
//! ([`GridMap::empty`], [`GridMap::from_ascii`], [`GridMap::random`]); a ROS map_server
//! map keeps the `origin` of its YAML (the lower-left corner of the image). Cells are
//! axis-aligned squares of `cell_size_m` with edges at `origin + k · cell_size_m`.
//! Row `m = 0` is the top row (largest y), column `n = 0` the left column (smallest x),
//! as in seed 002 §4.1 (there 1-based, here 0-based).

mod error;
mod load;
mod path;
pub mod ros;

pub use error::MapError;
pub use path::{DIAGONAL_COST_CELLS, NEIGHBOURS_8};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// Seed 002 §4.1: m is the vertical index (row, 0 = top row), n the horizontal (column,
/// 0 = left). 0-based here.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct Cell {
    pub m: i32,
    pub n: i32,
}

impl Cell {
    pub const fn new(m: i32, n: i32) -> Cell {
        Cell { m, n }
    }

    /// The cell displaced by (Δm, Δn).
    pub const fn offset(self, dm: i32, dn: i32) -> Cell {
        Cell {
            m: self.m + dm,
            n: self.n + dn,
        }
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "(m {}, n {})", self.m, self.n)
    }
}

/// An occupancy grid: `rows × cols` square cells, row-major, row 0 = top.
#[derive(Clone, Debug, PartialEq)]
pub struct GridMap {
    rows: usize,
    cols: usize,
    cell_size_m: f64,
    /// Map-frame coordinates of the lower-left corner of cell (rows − 1, 0) [m].
    origin_x_m: f64,
    origin_y_m: f64,
    occupied: Vec<bool>,
}

impl GridMap {
    /// A free map of `rows × cols` cells centred on the map origin (0, 0):
    /// the default arena, 10 × 10 cells of 0.5 m, spans −2.5 … 2.5 m on both axes.
    pub fn empty(rows: usize, cols: usize, cell_size_m: f64) -> GridMap {
        GridMap::centred(rows, cols, cell_size_m, vec![false; rows * cols])
    }

    fn centred(rows: usize, cols: usize, cell_size_m: f64, occupied: Vec<bool>) -> GridMap {
        GridMap {
            rows,
            cols,
            cell_size_m,
            origin_x_m: -(cols as f64) * cell_size_m / 2.0,
            origin_y_m: -(rows as f64) * cell_size_m / 2.0,
            occupied,
        }
    }

    /// A map with an explicit lower-left corner (map_server `origin`).
    pub fn with_origin(
        rows: usize,
        cols: usize,
        cell_size_m: f64,
        origin_m: (f64, f64),
        occupied: Vec<bool>,
    ) -> Result<GridMap, MapError> {
        if occupied.len() != rows * cols {
            return Err(MapError::Invalid {
                source_name: "in-memory map".into(),
                reason: format!(
                    "{} occupancy values for {rows}×{cols} cells",
                    occupied.len()
                ),
            });
        }
        check_cell_size("in-memory map", cell_size_m)?;
        Ok(GridMap {
            rows,
            cols,
            cell_size_m,
            origin_x_m: origin_m.0,
            origin_y_m: origin_m.1,
            occupied,
        })
    }

    /// `'#'` occupied, `'.'` free, rows top first, centred on (0, 0).
    pub fn from_ascii(rows: &[&str], cell_size_m: f64) -> Result<GridMap, MapError> {
        load::parse_ascii("ASCII map", rows, cell_size_m)
    }

    /// Loads a ROS map_server `map.yaml` (+ PGM, P5 or P2) or an ASCII `.txt` map
    /// (optional first line `cell_size_m: 0.5`, then `#`/`.` rows, top first).
    pub fn load(path: &std::path::Path) -> Result<GridMap, MapError> {
        load::load(path)
    }

    /// `round(occupied_fraction · rows · cols)` distinct cells chosen uniformly with a
    /// ChaCha8 generator seeded by `seed`, so the same seed always gives the same map.
    pub fn random(
        rows: usize,
        cols: usize,
        cell_size_m: f64,
        occupied_fraction: f64,
        seed: u64,
    ) -> GridMap {
        let total = rows * cols;
        let fraction = if occupied_fraction.is_finite() {
            occupied_fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let count = ((fraction * total as f64).round() as usize).min(total);
        let mut order: Vec<usize> = (0..total).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        order.shuffle(&mut rng);
        let mut occupied = vec![false; total];
        for &i in &order[..count] {
            occupied[i] = true;
        }
        GridMap::centred(rows, cols, cell_size_m, occupied)
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn cell_size_m(&self) -> f64 {
        self.cell_size_m
    }

    /// Lower-left corner of the map in the map frame [m].
    pub fn origin_m(&self) -> (f64, f64) {
        (self.origin_x_m, self.origin_y_m)
    }

    /// Row-major index of an on-map cell.
    pub fn index(&self, c: Cell) -> Option<usize> {
        self.contains(c)
            .then(|| c.m as usize * self.cols + c.n as usize)
    }

    /// The cell of a row-major index.
    pub fn cell_of_index(&self, i: usize) -> Cell {
        Cell::new((i / self.cols) as i32, (i % self.cols) as i32)
    }

    pub fn contains(&self, c: Cell) -> bool {
        c.m >= 0 && c.n >= 0 && (c.m as usize) < self.rows && (c.n as usize) < self.cols
    }

    /// Off-map counts as occupied.
    pub fn is_occupied(&self, c: Cell) -> bool {
        self.index(c).is_none_or(|i| self.occupied[i])
    }

    /// On the map and free.
    pub fn is_free(&self, c: Cell) -> bool {
        !self.is_occupied(c)
    }

    /// Marks a cell occupied or free; off-map cells are ignored.
    pub fn set_occupied(&mut self, c: Cell, occupied: bool) {
        if let Some(i) = self.index(c) {
            self.occupied[i] = occupied;
        }
    }

    /// Row-major occupancy, row 0 = top.
    pub fn occupancy(&self) -> &[bool] {
        &self.occupied
    }

    /// The report's `get_n_m`: the cell containing (x, y) in the map frame; `None` off the
    /// map or for NaN. A point on an inner edge belongs to the cell to its right / below
    /// the edge line going up (floor rounding), the right and top map edges are outside.
    pub fn cell_at(&self, x_m: f64, y_m: f64) -> Option<Cell> {
        let col = ((x_m - self.origin_x_m) / self.cell_size_m).floor();
        let row_from_bottom = ((y_m - self.origin_y_m) / self.cell_size_m).floor();
        // NaN fails both comparisons and is rejected here.
        let inside = (0.0..self.cols as f64).contains(&col)
            && (0.0..self.rows as f64).contains(&row_from_bottom);
        if !inside {
            return None;
        }
        Some(Cell::new(
            self.rows as i32 - 1 - row_from_bottom as i32,
            col as i32,
        ))
    }

    /// Centre of a cell in the map frame [m] (also defined for off-map cells, by extension).
    pub fn centre_of(&self, c: Cell) -> (f64, f64) {
        let x_m = self.origin_x_m + (f64::from(c.n) + 0.5) * self.cell_size_m;
        let y_m = self.origin_y_m + (self.rows as f64 - f64::from(c.m) - 0.5) * self.cell_size_m;
        (x_m, y_m)
    }

    /// `(x_min, x_max, y_min, y_max)` of the map in the map frame [m].
    pub fn bounds_m(&self) -> (f64, f64, f64, f64) {
        (
            self.origin_x_m,
            self.origin_x_m + self.cols as f64 * self.cell_size_m,
            self.origin_y_m,
            self.origin_y_m + self.rows as f64 * self.cell_size_m,
        )
    }

    /// Free cells in row-major order.
    pub fn free_cells(&self) -> Vec<Cell> {
        (0..self.rows * self.cols)
            .filter(|&i| !self.occupied[i])
            .map(|i| self.cell_of_index(i))
            .collect()
    }

    /// Whether a move of (Δm, Δn) ∈ {−1, 0, 1}² from `from` is allowed: the target is free
    /// and, for a diagonal, both orthogonal cells it passes between are free (no corner
    /// cutting: the robot, a 0.5 m disc on 0.5 m cells, would clip the corner).
    pub fn move_allowed(&self, from: Cell, dm: i32, dn: i32) -> bool {
        let to = from.offset(dm, dn);
        if self.is_occupied(to) {
            return false;
        }
        dm == 0 || dn == 0 || (self.is_free(from.offset(dm, 0)) && self.is_free(from.offset(0, dn)))
    }

    /// Dijkstra on the 8-connected grid: orthogonal step = 1 cell, diagonal = √2 cells,
    /// diagonals only when [`GridMap::move_allowed`] (no corner cutting). Returns the cells
    /// from `from` to `to` inclusive and the length in metres; `None` if either end is
    /// occupied or no path exists. The task models use the same move rule.
    pub fn shortest_path_8(&self, from: Cell, to: Cell) -> Option<(Vec<Cell>, f64)> {
        path::shortest_path_8(self, from, to)
    }

    /// Shortest 8-connected distance [m] from every cell to `goal` (row-major, +∞ where
    /// unreachable or occupied); one Dijkstra for all starts.
    pub fn distances_to(&self, goal: Cell) -> Vec<f64> {
        path::distances_to(self, goal)
    }

    /// Stable hash (FNV-1a 64) of size, cell size and occupancy, e.g. `10x10@0.5:9c1e…`.
    pub fn identity(&self) -> String {
        let mut h = Fnv1a::new();
        h.write(&(self.rows as u64).to_le_bytes());
        h.write(&(self.cols as u64).to_le_bytes());
        h.write(&self.cell_size_m.to_le_bytes());
        for &o in &self.occupied {
            h.write(&[u8::from(o)]);
        }
        format!(
            "{}x{}@{}:{:016x}",
            self.rows,
            self.cols,
            self.cell_size_m,
            h.finish()
        )
    }

    /// The map as ASCII rows (`#`/`.`), top first.
    pub fn to_ascii(&self) -> Vec<String> {
        (0..self.rows)
            .map(|m| {
                (0..self.cols)
                    .map(|n| {
                        if self.occupied[m * self.cols + n] {
                            '#'
                        } else {
                            '.'
                        }
                    })
                    .collect()
            })
            .collect()
    }
}

fn check_cell_size(source_name: &str, cell_size_m: f64) -> Result<(), MapError> {
    if cell_size_m.is_finite() && cell_size_m > 0.0 {
        Ok(())
    } else {
        Err(MapError::Invalid {
            source_name: source_name.into(),
            reason: format!("cell size must be a positive number of metres, got {cell_size_m}"),
        })
    }
}

/// FNV-1a, 64 bit: a tiny stable hash (std's hashers are not stable across releases).
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a(u64);

impl Fnv1a {
    pub const fn new() -> Fnv1a {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }

    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    pub const fn finish(self) -> u64 {
        self.0
    }
}

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a::new()
    }
}

#[cfg(test)]
mod tests;
