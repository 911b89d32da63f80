//! Dijkstra on the 8-connected grid (the optimum that task policies are compared with).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::{Cell, GridMap};

/// The 8 neighbour offsets (Δm, Δn): N, NE, E, SE, S, SW, W, NW (clockwise from north).
pub const NEIGHBOURS_8: [(i32, i32); 8] = [
    (-1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
];

/// Length of a diagonal step in cells.
pub const DIAGONAL_COST_CELLS: f64 = std::f64::consts::SQRT_2;

/// Costs are non-negative finite floats, whose IEEE bit patterns order like the values:
/// the heap key is (bits, index) so equal costs pop in row-major order, deterministically.
fn run(map: &GridMap, source: Cell, stop_at: Option<Cell>) -> (Vec<f64>, Vec<usize>) {
    let total = map.rows() * map.cols();
    let mut dist = vec![f64::INFINITY; total];
    let mut parent = vec![usize::MAX; total];
    let Some(s) = map.index(source).filter(|_| map.is_free(source)) else {
        return (dist, parent);
    };
    let step_m = map.cell_size_m();
    dist[s] = 0.0;
    let mut heap = BinaryHeap::new();
    heap.push(Reverse((0.0f64.to_bits(), s)));
    while let Some(Reverse((bits, i))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[i] {
            continue;
        }
        let c = map.cell_of_index(i);
        if Some(c) == stop_at {
            break;
        }
        for &(dm, dn) in &NEIGHBOURS_8 {
            // Moves are symmetric (move_allowed(a→b) == move_allowed(b→a)), so distances
            // from a source equal distances to it.
            if !map.move_allowed(c, dm, dn) {
                continue;
            }
            let cost = if dm != 0 && dn != 0 {
                DIAGONAL_COST_CELLS * step_m
            } else {
                step_m
            };
            let Some(j) = map.index(c.offset(dm, dn)) else {
                continue;
            };
            let nd = d + cost;
            if nd < dist[j] {
                dist[j] = nd;
                parent[j] = i;
                heap.push(Reverse((nd.to_bits(), j)));
            }
        }
    }
    (dist, parent)
}

pub(crate) fn shortest_path_8(map: &GridMap, from: Cell, to: Cell) -> Option<(Vec<Cell>, f64)> {
    if map.is_occupied(from) || map.is_occupied(to) {
        return None;
    }
    let (dist, parent) = run(map, from, Some(to));
    let t = map.index(to)?;
    if !dist[t].is_finite() {
        return None;
    }
    let mut cells = vec![to];
    let mut i = t;
    while parent[i] != usize::MAX {
        i = parent[i];
        cells.push(map.cell_of_index(i));
    }
    cells.reverse();
    Some((cells, dist[t]))
}

pub(crate) fn distances_to(map: &GridMap, goal: Cell) -> Vec<f64> {
    run(map, goal, None).0
}
