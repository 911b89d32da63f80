//! The world's obstacles for fast queries: occupied cells of a [`GridMap`] plus the arena
//! walls (everything off the map is occupied), stored bottom row first so that cell
//! (ix, iy) spans [x0 + ix·c, x0 + (ix+1)·c) × [y0 + iy·c, y0 + (iy+1)·c).

use gridmap::{Cell, GridMap};

/// Occupancy in grid coordinates counted from the lower-left corner.
#[derive(Clone, Debug)]
pub struct Occupancy {
    cols: i64,
    rows: i64,
    cell_m: f64,
    x0_m: f64,
    y0_m: f64,
    /// Row-major from the bottom row.
    occupied: Vec<bool>,
}

impl Occupancy {
    /// The obstacles of `map` (gridmap rows are counted from the top; converted here).
    pub fn from_map(map: &GridMap) -> Occupancy {
        let (rows, cols) = (map.rows(), map.cols());
        let mut occupied = vec![false; rows * cols];
        for iy in 0..rows {
            for ix in 0..cols {
                let cell = Cell::new((rows - 1 - iy) as i32, ix as i32);
                occupied[iy * cols + ix] = map.is_occupied(cell);
            }
        }
        let (x0_m, _, y0_m, _) = map.bounds_m();
        Occupancy {
            cols: cols as i64,
            rows: rows as i64,
            cell_m: map.cell_size_m(),
            x0_m,
            y0_m,
            occupied,
        }
    }

    /// True for an occupied or off-map cell.
    #[inline]
    fn blocked(&self, ix: i64, iy: i64) -> bool {
        if ix < 0 || iy < 0 || ix >= self.cols || iy >= self.rows {
            return true;
        }
        self.occupied[(iy * self.cols + ix) as usize]
    }

    /// True if a disc of `radius_m` at (x, y) overlaps an occupied cell or a wall.
    /// Touching (distance exactly `radius_m`) is not an overlap.
    pub fn disc_collides(&self, x_m: f64, y_m: f64, radius_m: f64) -> bool {
        if !(x_m.is_finite() && y_m.is_finite()) {
            return true;
        }
        let c = self.cell_m;
        // A centre off the map is in the off-map wall (and its cell index, 1e20 m away,
        // would not fit an i64: the saturated index put the wall far from the disc).
        let (x1_m, y1_m) = (
            self.x0_m + self.cols as f64 * c,
            self.y0_m + self.rows as f64 * c,
        );
        if !(self.x0_m..=x1_m).contains(&x_m) || !(self.y0_m..=y1_m).contains(&y_m) {
            return true;
        }
        let gx = |x: f64| ((x - self.x0_m) / c).floor() as i64;
        let gy = |y: f64| ((y - self.y0_m) / c).floor() as i64;
        let r2 = radius_m * radius_m;
        for iy in gy(y_m - radius_m)..=gy(y_m + radius_m) {
            for ix in gx(x_m - radius_m)..=gx(x_m + radius_m) {
                if !self.blocked(ix, iy) {
                    continue;
                }
                // Nearest point of the square to the disc centre.
                let (cx0, cy0) = (self.x0_m + ix as f64 * c, self.y0_m + iy as f64 * c);
                let nx = x_m.clamp(cx0, cx0 + c);
                let ny = y_m.clamp(cy0, cy0 + c);
                let (dx, dy) = (x_m - nx, y_m - ny);
                if dx * dx + dy * dy < r2 {
                    return true;
                }
            }
        }
        false
    }

    /// Distance [m] along the unit direction (dx, dy) from (x, y) to the first occupied
    /// cell or wall, or `f64::INFINITY` if there is none within `max_m`. Grid DDA
    /// (Amanatides & Woo): visits each crossed cell once, no sampling gaps. A start inside
    /// an obstacle gives 0.
    pub fn cast_ray(&self, x_m: f64, y_m: f64, dx: f64, dy: f64, max_m: f64) -> f64 {
        let c = self.cell_m;
        let gx = (x_m - self.x0_m) / c;
        let gy = (y_m - self.y0_m) / c;
        let mut ix = gx.floor() as i64;
        let mut iy = gy.floor() as i64;
        if self.blocked(ix, iy) {
            return 0.0;
        }
        let (step_x, t_delta_x, mut t_max_x) = axis(gx, dx, c);
        let (step_y, t_delta_y, mut t_max_y) = axis(gy, dy, c);
        loop {
            let t;
            if t_max_x < t_max_y {
                ix += step_x;
                t = t_max_x;
                t_max_x += t_delta_x;
            } else {
                iy += step_y;
                t = t_max_y;
                t_max_y += t_delta_y;
            }
            if t > max_m {
                return f64::INFINITY;
            }
            if self.blocked(ix, iy) {
                return t;
            }
        }
    }
}

/// DDA set-up along one axis: (cell step, distance per cell, distance to the first edge).
#[inline]
fn axis(g: f64, d: f64, cell_m: f64) -> (i64, f64, f64) {
    if d > 0.0 {
        (1, cell_m / d, (g.floor() + 1.0 - g) * cell_m / d)
    } else if d < 0.0 {
        (-1, cell_m / -d, (g - g.floor()) * cell_m / -d)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arena() -> Occupancy {
        // 10 × 10 cells of 0.5 m: walls at ±2.5 m; one obstacle cell (row 4, col 7)
        // spanning x ∈ [1.0, 1.5], y ∈ [0.0, 0.5].
        let mut map = GridMap::empty(10, 10, 0.5);
        map.set_occupied(Cell::new(4, 7), true);
        Occupancy::from_map(&map)
    }

    #[test]
    fn ray_along_x_hits_the_obstacle_face() {
        // From (0, 0.25) along +x: the cell's left face at x = 1.0 → 1.0 m.
        let o = arena();
        assert!((o.cast_ray(0.0, 0.25, 1.0, 0.0, 5.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ray_along_minus_y_hits_the_wall() {
        // From (0, 0.25) along −y: the wall at y = −2.5 → 2.75 m.
        let o = arena();
        assert!((o.cast_ray(0.0, 0.25, 0.0, -1.0, 5.0) - 2.75).abs() < 1e-12);
    }

    #[test]
    fn diagonal_ray_hits_the_corner_wall_at_the_right_distance() {
        // From (0,0) along 45°: walls at x = 2.5 and y = 2.5 meet at the corner,
        // distance 2.5 √2 = 3.5355 m (the obstacle cell is below that line).
        let o = arena();
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let d = o.cast_ray(0.0, 0.0, s, s, 5.0);
        assert!((d - 2.5 * std::f64::consts::SQRT_2).abs() < 1e-9, "{d}");
    }

    #[test]
    fn nothing_within_max_range_is_infinite() {
        let o = arena();
        assert_eq!(o.cast_ray(0.0, 0.25, 0.0, 1.0, 1.0), f64::INFINITY);
    }

    #[test]
    fn disc_collides_only_when_it_overlaps() {
        let o = arena();
        // Radius 0.25: centre 0.26 m left of the obstacle face is free, 0.24 m is not.
        assert!(!o.disc_collides(0.74, 0.25, 0.25));
        assert!(o.disc_collides(0.76, 0.25, 0.25));
        // Near the obstacle's corner (1.0, 0.5): diagonal distance counts, not the box.
        // (0.85, 0.65) is 0.212 m from the corner → overlap; (0.8, 0.7) is 0.283 m → free.
        assert!(o.disc_collides(0.85, 0.65, 0.25));
        assert!(!o.disc_collides(0.8, 0.7, 0.25));
        // Arena wall at x = 2.5.
        assert!(!o.disc_collides(2.24, -1.0, 0.25));
        assert!(o.disc_collides(2.26, -1.0, 0.25));
        assert!(o.disc_collides(f64::NAN, 0.0, 0.25));
        // Far off the map (issue 15: start_x_m:=1e20 was free), any distance.
        for far in [3.0, 1e10, 1e20, -1e300, f64::MAX] {
            assert!(o.disc_collides(far, 0.0, 0.25), "{far}");
            assert!(o.disc_collides(0.0, far, 0.25), "{far}");
        }
    }
}
