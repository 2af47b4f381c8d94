//! Null-space-based behavioural control (NSBC): task outputs and their fusion.
//!
//! A task contributes a velocity `v = J+ (rho_d_dot + Lambda (rho_d - rho))`
//! (eq. 4) and the null-space projector `N = I - J+ J` of its Jacobian.
//! [`fuse`] combines an ordered stack of any length by priority,
//! `v = v1 + N1 (v2 + N2 (v3 + ...))` (eq. 5), so a task's velocity is never
//! disturbed by the tasks below it: `J1 v = J1 v1` whatever the lower tasks do.
//!
//! Distance tasks with several active rows (stacked obstacles) use
//! `J+ = (J^T J)+ J^T`, an identity of the Moore-Penrose inverse: `J^T J` is
//! 2x2 whatever the number of rows, so any number of obstacles costs a fixed,
//! allocation-free 2x2 pseudo-inverse, and rank-deficient stacks (three
//! obstacles, collinear rows) are handled without special cases.

use nalgebra::{Matrix2, Vector2};

/// Velocity and null-space projector of one task at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskOutput {
    /// Task velocity (m/s).
    pub velocity: Vector2<f64>,
    /// Null-space projector `N = I - J+ J`.
    pub null_space: Matrix2<f64>,
}

impl TaskOutput {
    /// A task that is not active: no velocity, everything passes through.
    pub fn inactive() -> Self {
        Self { velocity: Vector2::zeros(), null_space: Matrix2::identity() }
    }

    /// A task with full-rank `J` (`N = 0`): nothing below it passes.
    pub fn full_rank(velocity: Vector2<f64>) -> Self {
        Self { velocity, null_space: Matrix2::zeros() }
    }
}

/// Fuses task outputs ordered highest priority first (eq. 5).
pub fn fuse(tasks: &[TaskOutput]) -> Vector2<f64> {
    tasks.iter().rev().fold(Vector2::zeros(), |below, task| task.velocity + task.null_space * below)
}

/// Rows of a distance task: unit directions `r_i` away from each point and
/// the gained errors `Lambda (D - d_i)`, accumulated as `J^T J` and `J^T e`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceRows {
    jtj: Matrix2<f64>,
    jte: Vector2<f64>,
    rows: usize,
}

impl Default for DistanceRows {
    fn default() -> Self {
        Self { jtj: Matrix2::zeros(), jte: Vector2::zeros(), rows: 0 }
    }
}

impl DistanceRows {
    /// Adds the row `rho = ||p - p_o||`, `J = r^T`, task error `gain (desired - rho)`.
    ///
    /// A point exactly at `p` has no direction and is skipped.
    pub fn push(&mut self, r: Vector2<f64>, error: f64) {
        self.jtj += r * r.transpose();
        self.jte += r * error;
        self.rows += 1;
    }

    /// Number of active rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether no row is active.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// The task output: `v = J+ e`, `N = I - J+ J`.
    pub fn output(&self) -> TaskOutput {
        let (pinv, null_space) = pinv_sym2(&self.jtj);
        TaskOutput { velocity: pinv * self.jte, null_space }
    }
}

/// Moore-Penrose pseudo-inverse of a symmetric positive semi-definite 2x2
/// matrix `M = J^T J`, and the projector onto its null space, `I - M+ M`.
///
/// The projector is built from the eigenvectors, so it is exactly `0` for a
/// full-rank stack and exactly idempotent for rank one.
fn pinv_sym2(m: &Matrix2<f64>) -> (Matrix2<f64>, Matrix2<f64>) {
    let (a, b, d) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
    let mean = 0.5 * (a + d);
    let radius = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = (mean + radius, mean - radius);
    // Rows are unit directions, so eigenvalues are of order 1 or exactly 0.
    let tol = 1e-9 * l1.max(1.0);
    if l1 <= tol {
        return (Matrix2::zeros(), Matrix2::identity());
    }
    let e1 = if b.abs() > 1e-300 {
        Vector2::new(b, l1 - a).normalize()
    } else if a >= d {
        Vector2::new(1.0, 0.0)
    } else {
        Vector2::new(0.0, 1.0)
    };
    let p1 = e1 * e1.transpose();
    let p2 = Matrix2::identity() - p1;
    if l2 <= tol { (p1 / l1, p2) } else { (p1 / l1 + p2 / l2, Matrix2::zeros()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(deg: f64) -> Vector2<f64> {
        let r = deg.to_radians();
        Vector2::new(r.cos(), r.sin())
    }

    /// The output of distance rows given as (direction in degrees, error).
    fn output_of(rows: &[(f64, f64)]) -> TaskOutput {
        let mut distance = DistanceRows::default();
        for &(deg, e) in rows {
            distance.push(unit(deg), e);
        }
        distance.output()
    }

    fn assert_mat_close(a: &Matrix2<f64>, b: &Matrix2<f64>, tol: f64) {
        assert!((a - b).abs().max() < tol, "{a} != {b}");
    }

    #[test]
    fn single_row_gives_projector_orthogonal_to_r() {
        let r = unit(30.0);
        let out = output_of(&[(30.0, 0.4)]);
        assert!((out.velocity - r * 0.4).norm() < 1e-12);
        assert_mat_close(&out.null_space, &(Matrix2::identity() - r * r.transpose()), 1e-12);
    }

    #[test]
    fn null_space_is_idempotent_and_annihilates_j() {
        for deg in [0.0, 17.0, 45.0, 90.0, 133.0, 250.0] {
            let r = unit(deg);
            let n = output_of(&[(deg, 1.0)]).null_space;
            assert_mat_close(&(n * n), &n, 1e-12);
            assert!((r.transpose() * n).norm() < 1e-12, "J N != 0 at {deg} deg");
        }
    }

    #[test]
    fn two_independent_rows_are_full_rank() {
        let out = output_of(&[(100.0, 0.2), (-80.0 + 30.0, -0.1)]);
        assert_mat_close(&out.null_space, &Matrix2::zeros(), 1e-12);
        // v solves J v = e exactly.
        assert!((unit(100.0).dot(&out.velocity) - 0.2).abs() < 1e-12);
        assert!((unit(-50.0).dot(&out.velocity) + 0.1).abs() < 1e-12);
    }

    #[test]
    fn three_rows_give_least_squares_velocity() {
        let out = output_of(&[(0.0, 1.0), (120.0, 1.0), (240.0, 1.0)]);
        // Symmetric pushes cancel: least-squares velocity is zero, rank 2.
        assert!(out.velocity.norm() < 1e-12);
        assert_mat_close(&out.null_space, &Matrix2::zeros(), 1e-12);
    }

    #[test]
    fn collinear_rows_keep_the_tangent_free() {
        let out = output_of(&[(0.0, 0.3), (180.0, 0.1)]);
        let n = out.null_space;
        assert_mat_close(&(n * n), &n, 1e-12);
        assert!((n * unit(90.0) - unit(90.0)).norm() < 1e-12);
        assert!((out.velocity - Vector2::new(0.1, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn higher_priority_velocity_is_unchanged_by_lower_tasks() {
        let r = unit(60.0);
        let top = output_of(&[(60.0, 0.5)]);
        let v_top = r.dot(&fuse(&[top]));
        for lower in [Vector2::new(3.0, -1.0), Vector2::new(-2.0, 7.0), Vector2::zeros()] {
            let middle = TaskOutput {
                velocity: Vector2::new(0.3, 0.9),
                null_space: Matrix2::identity() - unit(10.0) * unit(10.0).transpose(),
            };
            let v = fuse(&[top, middle, TaskOutput::full_rank(lower)]);
            assert!((r.dot(&v) - v_top).abs() < 1e-12);
        }
    }

    #[test]
    fn full_rank_top_task_blocks_everything_below() {
        let v = fuse(&[
            TaskOutput::full_rank(Vector2::new(1.0, 2.0)),
            TaskOutput::full_rank(Vector2::new(5.0, 5.0)),
        ]);
        assert_eq!(v, Vector2::new(1.0, 2.0));
    }
}
