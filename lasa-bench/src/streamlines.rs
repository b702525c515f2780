//! Streamlines of a 2-D velocity field for the field figure (paper Fig. 5): curves traced along
//! the field's direction f / ‖f‖ with midpoint (RK2) steps of fixed length ([`trace`]), from a
//! regular grid of seeds ([`from_seed_grid`]), on a field sampled on a grid and interpolated
//! bilinearly ([`GridField`]).

/// A 2-D field sampled on an n × n grid over a box, interpolated bilinearly between samples.
#[derive(Debug, Clone, Copy)]
pub struct GridField<'a> {
    /// The box: x range and y range.
    pub bounds: ([f64; 2], [f64; 2]),
    /// Grid resolution (n × n samples, n ≥ 2).
    pub n: usize,
    /// The samples, row-major over (iy, ix), each [fx, fy].
    pub grid: &'a [[f64; 2]],
}

impl GridField<'_> {
    /// The bilinear interpolant at `p`; `None` outside the box.
    pub fn at(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let ([x0, x1], [y0, y1]) = self.bounds;
        let n = self.n;
        let gx = (p[0] - x0) / (x1 - x0) * (n - 1) as f64;
        let gy = (p[1] - y0) / (y1 - y0) * (n - 1) as f64;
        if !(gx >= 0.0 && gy >= 0.0 && gx <= (n - 1) as f64 && gy <= (n - 1) as f64) {
            return None;
        }
        let (ix, iy) = ((gx as usize).min(n - 2), (gy as usize).min(n - 2));
        let (fx, fy) = (gx - ix as f64, gy - iy as f64);
        let g = |i: usize, j: usize| self.grid[j * n + i];
        let mut out = [0.0; 2];
        for (k, o) in out.iter_mut().enumerate() {
            *o = (1.0 - fx) * (1.0 - fy) * g(ix, iy)[k]
                + fx * (1.0 - fy) * g(ix + 1, iy)[k]
                + (1.0 - fx) * fy * g(ix, iy + 1)[k]
                + fx * fy * g(ix + 1, iy + 1)[k];
        }
        Some(out)
    }
}

/// The streamline from `start`: at most `max_steps` midpoint steps of length `h` along
/// f / ‖f‖. It stops where `field` is undefined (`None`, e.g. outside its box) or stalls
/// (‖f‖ ≤ 1e-9), and once it comes within 2h of `target`. The points include `start`.
pub fn trace(
    field: impl Fn([f64; 2]) -> Option<[f64; 2]>,
    start: [f64; 2],
    h: f64,
    max_steps: usize,
    target: [f64; 2],
) -> Vec<(f64, f64)> {
    let dir = |q: [f64; 2]| -> Option<[f64; 2]> {
        let f = field(q)?;
        let s = f[0].hypot(f[1]);
        (s > 1e-9).then(|| [f[0] / s, f[1] / s])
    };
    let mut p = start;
    let mut line = vec![(p[0], p[1])];
    for _ in 0..max_steps {
        let Some(k1) = dir(p) else { break };
        let mid = [p[0] + 0.5 * h * k1[0], p[1] + 0.5 * h * k1[1]];
        let Some(k2) = dir(mid) else { break };
        p = [p[0] + h * k2[0], p[1] + h * k2[1]];
        line.push((p[0], p[1]));
        if (p[0] - target[0]).hypot(p[1] - target[1]) < 2.0 * h {
            break;
        }
    }
    line
}

/// Seeds per axis of [`from_seed_grid`].
pub const SEEDS_PER_AXIS: usize = 13;

/// Steps per streamline of [`from_seed_grid`].
pub const MAX_STEPS: usize = 120;

/// The streamlines of the field figure: one [`trace`] from the centre of each cell of a
/// [`SEEDS_PER_AXIS`]² grid over `bounds`, with steps of 0.4 % of the box's larger side, at
/// most [`MAX_STEPS`] of them; lines of three points or fewer are dropped.
pub fn from_seed_grid(
    field: impl Fn([f64; 2]) -> Option<[f64; 2]>,
    bounds: ([f64; 2], [f64; 2]),
    target: [f64; 2],
) -> Vec<Vec<(f64, f64)>> {
    let ([x0, x1], [y0, y1]) = bounds;
    let seeds = SEEDS_PER_AXIS;
    let h = 0.004 * (x1 - x0).max(y1 - y0);
    let mut lines = Vec::new();
    for sj in 0..seeds {
        for si in 0..seeds {
            let start = [
                x0 + (si as f64 + 0.5) / seeds as f64 * (x1 - x0),
                y0 + (sj as f64 + 0.5) / seeds as f64 * (y1 - y0),
            ];
            let line = trace(&field, start, h, MAX_STEPS, target);
            if line.len() > 3 {
                lines.push(line);
            }
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contraction(q: [f64; 2]) -> Option<[f64; 2]> {
        Some([-q[0], -q[1]])
    }

    /// Distance of `p` from the ray through `dir` (|cross product| for a unit `dir`).
    fn off_ray(p: (f64, f64), dir: [f64; 2]) -> f64 {
        (p.0 * dir[1] - p.1 * dir[0]).abs()
    }

    /// ẋ = −x from (0.3, 0.4): straight to the origin along the ray, h closer every step, and
    /// stopped within 2h of it.
    #[test]
    fn a_streamline_of_a_contraction_runs_down_its_ray_to_the_origin() {
        let h = 0.01;
        let line = trace(contraction, [0.3, 0.4], h, 1000, [0.0, 0.0]);
        let r = |p: &(f64, f64)| p.0.hypot(p.1);
        assert_eq!(line[0], (0.3, 0.4));
        for w in line.windows(2) {
            assert!((r(&w[0]) - r(&w[1]) - h).abs() < 1e-12, "{w:?}");
        }
        assert!(line.iter().all(|&p| off_ray(p, [0.6, 0.8]) < 1e-12));
        let end = r(line.last().unwrap());
        assert!(end < 2.0 * h + 1e-12, "ends {end} from the origin");
        // 0.5 / h = 50 steps at the most (the stop comes within 2h).
        assert!((48..=50).contains(&(line.len() - 1)), "{}", line.len());
    }

    #[test]
    fn a_streamline_stops_where_the_field_ends_or_stalls() {
        // Defined only for x > 0.25: the line from (0.3, 0.4) leaves it within a few steps.
        let clipped = |q: [f64; 2]| (q[0] > 0.25).then(|| [-q[0], -q[1]]);
        let line = trace(clipped, [0.3, 0.4], 0.01, 1000, [0.0, 0.0]);
        assert!(line.len() < 12 && line.len() > 2, "{}", line.len());
        assert!(line.iter().all(|p| p.0 > 0.25 - 0.01));
        let still = |_: [f64; 2]| Some([0.0, 0.0]);
        assert_eq!(trace(still, [0.3, 0.4], 0.01, 1000, [0.0, 0.0]).len(), 1);
    }

    /// The bilinear interpolant reproduces a linear field exactly; outside the box it is none.
    #[test]
    fn the_grid_field_interpolates_a_linear_field_exactly() {
        let (n, bounds) = (5, ([-1.0, 1.0], [-2.0, 2.0]));
        let grid: Vec<[f64; 2]> = (0..n * n)
            .map(|k| {
                let (i, j) = (k % n, k / n);
                let (x, y) = (-1.0 + 0.5 * i as f64, -2.0 + 1.0 * j as f64);
                [-x + 0.5 * y, -y]
            })
            .collect();
        let f = GridField {
            bounds,
            n,
            grid: &grid,
        };
        for p in [[0.3, -1.7], [-1.0, 2.0], [1.0, -2.0], [0.0, 0.123]] {
            let v = f.at(p).unwrap();
            assert!((v[0] - (-p[0] + 0.5 * p[1])).abs() < 1e-12, "{p:?}");
            assert!((v[1] + p[1]).abs() < 1e-12, "{p:?}");
        }
        assert!(f.at([1.01, 0.0]).is_none() && f.at([0.0, -2.01]).is_none());
    }

    /// Every seeded streamline of ẋ = −x on its grid heads straight for the origin.
    #[test]
    fn seeded_streamlines_of_a_contraction_head_for_the_origin() {
        let n = 9;
        let bounds = ([-1.0, 1.0], [-1.0, 1.0]);
        let grid: Vec<[f64; 2]> = (0..n * n)
            .map(|k| {
                let (i, j) = (k % n, k / n);
                [1.0 - 0.25 * i as f64, 1.0 - 0.25 * j as f64]
            })
            .collect();
        let f = GridField {
            bounds,
            n,
            grid: &grid,
        };
        let lines = from_seed_grid(|p| f.at(p), bounds, [0.0, 0.0]);
        // The centre seed is the origin itself, where the field vanishes: no line from it.
        assert_eq!(lines.len(), SEEDS_PER_AXIS * SEEDS_PER_AXIS - 1);
        for line in &lines {
            let (x, y) = line[0];
            let r0 = x.hypot(y);
            let dir = [x / r0, y / r0];
            assert!(line.iter().all(|&p| off_ray(p, dir) < 1e-9), "{line:?}");
            let r: Vec<f64> = line.iter().map(|p| p.0.hypot(p.1)).collect();
            assert!(r.windows(2).all(|w| w[1] < w[0]), "{r:?}");
        }
    }
}
