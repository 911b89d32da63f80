//! Grid ↔ nav_msgs/OccupancyGrid: the arena as `/map` (sim), the sonar belief as
//! `/executor/sensed_map` (executor), and back (viz draws policy arrows on `/map`'s cells).
//!
//! OccupancyGrid rows start at the bottom (`info.origin` is the lower-left corner, y grows
//! with the row index); ours start at the top (row m = 0 is the largest y). This module is
//! the only place that flips between the two.

use msgs::{Header, MapMetaData, OccupancyGrid, Point, Pose, Quaternion, Time};

use crate::{Cell, GridMap};

/// An OccupancyGrid over `map`'s cells in `frame_id`, each cell's value from `value`
/// (0 free … 100 occupied, −1 unknown).
pub fn occupancy_grid(
    map: &GridMap,
    stamp: Time,
    frame_id: &str,
    value: impl Fn(Cell) -> i8,
) -> OccupancyGrid {
    let (rows, cols) = (map.rows(), map.cols());
    let mut data = Vec::with_capacity(rows * cols);
    for row_from_bottom in 0..rows {
        let m = (rows - 1 - row_from_bottom) as i32;
        data.extend((0..cols as i32).map(|n| value(Cell::new(m, n))));
    }
    let (x0, y0) = map.origin_m();
    OccupancyGrid {
        header: Header::new(stamp, frame_id),
        info: MapMetaData {
            map_load_time: stamp,
            resolution: map.cell_size_m() as f32,
            width: u32::try_from(cols).unwrap_or(u32::MAX),
            height: u32::try_from(rows).unwrap_or(u32::MAX),
            origin: Pose {
                position: Point {
                    x: x0,
                    y: y0,
                    z: 0.0,
                },
                orientation: Quaternion::default(),
            },
        },
        data,
    }
}

/// The arena: 100 on occupied cells, 0 on free ones.
pub fn arena_grid(map: &GridMap, stamp: Time, frame_id: &str) -> OccupancyGrid {
    occupancy_grid(map, stamp, frame_id, |c| {
        if map.is_occupied(c) {
            OccupancyGrid::OCCUPIED
        } else {
            OccupancyGrid::FREE
        }
    })
}

/// The cell geometry of an OccupancyGrid as a [`GridMap`] (a cell is occupied when its
/// value is at least 50; unknown counts as free); `None` for a grid whose data does not
/// fill `width × height` or whose resolution is not positive.
pub fn grid_of(msg: &OccupancyGrid) -> Option<GridMap> {
    let (cols, rows) = (msg.info.width as usize, msg.info.height as usize);
    if msg.data.len() != rows * cols {
        return None;
    }
    let mut occupied = vec![false; rows * cols];
    for (i, v) in msg.data.iter().enumerate() {
        let (row_from_bottom, n) = (i / cols, i % cols);
        occupied[(rows - 1 - row_from_bottom) * cols + n] = *v >= 50;
    }
    let p = msg.info.origin.position;
    GridMap::with_origin(
        rows,
        cols,
        f64::from(msg.info.resolution),
        (p.x, p.y),
        occupied,
    )
    .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arena_rows_are_flipped_to_bottom_first() {
        // Top row "#.." and bottom row "..#": in the message the bottom row comes first.
        let map = GridMap::from_ascii(&["#..", "..#"], 0.5).unwrap();
        let g = arena_grid(&map, Time::default(), "map");
        assert_eq!(g.data, vec![0, 0, 100, 100, 0, 0]);
        assert_eq!((g.info.width, g.info.height), (3, 2));
        assert_eq!(g.info.resolution, 0.5);
        // Centred: 1.5 m wide, 1 m high → lower-left corner at (−0.75, −0.5).
        assert_eq!(
            (g.info.origin.position.x, g.info.origin.position.y),
            (-0.75, -0.5)
        );
        assert_eq!(g.header.frame_id, "map");
        assert_eq!(grid_of(&g), Some(map));
    }

    #[test]
    fn a_grid_whose_data_does_not_fill_it_is_refused() {
        let mut g = arena_grid(&GridMap::empty(2, 2, 0.5), Time::default(), "map");
        g.data.pop();
        assert_eq!(grid_of(&g), None);
    }
}
