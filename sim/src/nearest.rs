//! The distance from a robot to the nearest other robot, for the run's
//! closest approaches, at a cost that does not grow with the swarm.
//!
//! A uniform grid over the arena holds every robot's latest position, its
//! cells sized so that there are about as many cells as robots. A query
//! searches rings of cells outward from the robot's own and stops once the
//! best distance found is no farther than the next ring can be, so the
//! answer is exact (the same minimum the scan of every robot gives), and
//! with robots spread over the arena it reads a few cells whatever their
//! number. Positions outside the arena (the station admits a margin) are
//! filed in the nearest edge cell: the projection onto the grid never
//! brings two points closer, so the ring bound still holds.
//!
//! ```
//! use nalgebra::Vector2;
//! use swarm_runtime::scenario::Arena;
//! use swarm_sim::nearest::NearestRobot;
//!
//! let mut grid = NearestRobot::new(&Arena { min: [0.0, 0.0], max: [100.0, 100.0] }, 3);
//! assert_eq!(grid.place(0, Vector2::new(1.0, 1.0)), f64::INFINITY, "alone so far");
//! assert_eq!(grid.place(1, Vector2::new(4.0, 5.0)), 5.0);
//! assert_eq!(grid.place(2, Vector2::new(90.0, 90.0)), (86.0f64.powi(2) + 85.0f64.powi(2)).sqrt());
//! ```

use nalgebra::Vector2;
use swarm_runtime::scenario::Arena;

/// The latest position of every robot, filed by grid cell.
#[derive(Debug, Clone)]
pub struct NearestRobot {
    min: Vector2<f64>,
    cell: f64,
    cols: usize,
    rows: usize,
    /// Robot indices per cell, row-major.
    cells: Vec<Vec<u32>>,
    /// Per robot: its latest position and cell, once placed.
    placed: Vec<Option<(Vector2<f64>, usize)>>,
}

impl NearestRobot {
    /// An empty grid over `arena` for `robots` robots.
    pub fn new(arena: &Arena, robots: usize) -> Self {
        let min = Vector2::from(arena.min);
        let size = Vector2::from(arena.max) - min;
        let area = (size.x * size.y).max(f64::MIN_POSITIVE);
        // About one robot per cell; never a cell count beyond 4 per robot
        // (a long thin arena), nor cells smaller than a millimetre.
        let mut cell = (area / robots.max(1) as f64).sqrt().max(1e-3);
        let count = |cell: f64| {
            let n = |extent: f64| ((extent / cell).ceil() as usize).max(1);
            (n(size.x), n(size.y))
        };
        let (cols, rows) = loop {
            let (c, r) = count(cell);
            if c.saturating_mul(r) <= 4 * robots.max(1) + 16 {
                break (c, r);
            }
            cell *= 1.5;
        };
        Self {
            min,
            cell,
            cols,
            rows,
            cells: vec![Vec::new(); cols * rows],
            placed: vec![None; robots],
        }
    }

    /// The cell (column, row) of `p`, clamped onto the grid.
    fn cell_of(&self, p: Vector2<f64>) -> (usize, usize) {
        let index = |x: f64, n: usize| ((x / self.cell).floor().max(0.0) as usize).min(n - 1);
        let d = p - self.min;
        (index(d.x, self.cols), index(d.y, self.rows))
    }

    /// Moves robot `i` to `p` and returns the distance from `p` to the
    /// nearest other robot placed so far (infinite if none): the minimum of
    /// `(other - p).norm()` over their latest positions.
    pub fn place(&mut self, i: usize, p: Vector2<f64>) -> f64 {
        let Some(slot) = self.placed.get(i) else { return f64::INFINITY };
        if let Some((_, cell)) = *slot {
            let members = &mut self.cells[cell];
            if let Some(k) = members.iter().position(|&j| j as usize == i) {
                members.swap_remove(k);
            }
        }
        let nearest = self.nearest(p);
        let (c, r) = self.cell_of(p);
        let cell = r * self.cols + c;
        self.cells[cell].push(i as u32);
        self.placed[i] = Some((p, cell));
        nearest
    }

    /// The nearest placed robot's distance from `p`.
    fn nearest(&self, p: Vector2<f64>) -> f64 {
        let (c, r) = self.cell_of(p);
        let mut best = f64::INFINITY;
        for ring in 0..self.cols.max(self.rows) {
            for (cc, rr) in ring_cells(c, r, ring, self.cols, self.rows) {
                for &j in &self.cells[rr * self.cols + cc] {
                    if let Some((q, _)) = self.placed[j as usize] {
                        best = best.min((q - p).norm());
                    }
                }
            }
            // Every cell of the next ring is at least `ring` cells away.
            if best <= ring as f64 * self.cell {
                break;
            }
        }
        best
    }
}

/// The cells at Chebyshev distance `ring` from `(c, r)` on a `cols` x
/// `rows` grid.
fn ring_cells(
    c: usize,
    r: usize,
    ring: usize,
    cols: usize,
    rows: usize,
) -> impl Iterator<Item = (usize, usize)> {
    let (c, r, ring) = (c as isize, r as isize, ring as isize);
    let inside = move |(x, y): (isize, isize)| {
        (x >= 0 && y >= 0 && (x as usize) < cols && (y as usize) < rows)
            .then_some((x as usize, y as usize))
    };
    let span = -ring..=ring;
    // Ring 0 is one cell: its top row is its bottom row.
    let edges = if ring == 0 { 1 } else { 2 };
    let top_bottom = span
        .flat_map(move |dx| [-ring, ring].into_iter().take(edges).map(move |dy| (c + dx, r + dy)));
    let sides = (-ring + 1..ring).flat_map(move |dy| [(c - ring, r + dy), (c + ring, r + dy)]);
    top_bottom.chain(sides).filter_map(inside)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Against the scan of every robot, bit for bit, over moves of robots
    /// spread out, clustered, and outside the arena.
    #[test]
    fn the_grid_s_nearest_robot_is_the_full_scan_s() {
        let arena = Arena { min: [-10.0, 0.0], max: [90.0, 40.0] };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for robots in [1, 2, 3, 17, 300] {
            let mut grid = NearestRobot::new(&arena, robots);
            let mut latest: Vec<Option<Vector2<f64>>> = vec![None; robots];
            for step in 0..4000 {
                let i = rng.random_range(0..robots);
                let p = match step % 3 {
                    0 => Vector2::new(rng.random_range(-10.0..90.0), rng.random_range(0.0..40.0)),
                    1 => Vector2::new(rng.random_range(5.0..5.5), rng.random_range(5.0..5.5)),
                    _ => Vector2::new(rng.random_range(-14.0..94.0), rng.random_range(-4.0..44.0)),
                };
                let scan = latest
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .filter_map(|(_, q)| *q)
                    .map(|q| (q - p).norm())
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(grid.place(i, p), scan, "{robots} robots, step {step}");
                latest[i] = Some(p);
            }
        }
    }

    #[test]
    fn rings_are_the_cells_at_their_distance() {
        let cells: Vec<_> = ring_cells(1, 1, 1, 3, 3).collect();
        assert_eq!(cells.len(), 8);
        assert_eq!(ring_cells(0, 0, 1, 3, 3).count(), 3, "clipped at the corner");
        assert_eq!(ring_cells(0, 0, 0, 1, 1).collect::<Vec<_>>(), [(0, 0)]);
    }

    #[test]
    fn cells_stay_about_as_many_as_robots() {
        let thin = Arena { min: [0.0, 0.0], max: [1e6, 1.0] };
        let grid = NearestRobot::new(&thin, 8);
        assert!(grid.cols * grid.rows <= 4 * 8 + 16, "{} x {}", grid.cols, grid.rows);
        assert!(NearestRobot::new(&thin, 8).place(9, Vector2::zeros()).is_infinite());
    }
}
