//! The ground the simulated robot walks on: its shape (a height over the world's x, y) and its
//! grip (a friction coefficient per place).
//!
//! Frames: the world {W}, z up; the ground at the start is z = 0 under the body's start point
//! unless the terrain says otherwise. Heights in m. The physics builds its colliders from the
//! same description (a half-space for flat and sloped ground, boxes for steps, a height field
//! for rough ground and height maps), so the height here is the one the feet meet.

use crate::paper::rng::SplitMix64;

/// The ground's shape.
#[derive(Debug, Clone, PartialEq)]
pub enum TerrainShape {
    /// The plane z = 0 (the paper's ground).
    Flat,
    /// A plane through the origin rising at `angle` (rad, negative: falling) along the
    /// horizontal direction `heading` (rad from +x towards +y).
    Slope { angle: f64, heading: f64 },
    /// Steps across the walking direction (+x): the first edge at x = `distance` (m), then one
    /// every `depth` (m); each rises by `height` (m; negative: a staircase down, the start
    /// standing on its top). One step is a curb.
    Steps { height: f64, depth: f64, distance: f64, count: usize },
    /// A grid of heights (rough ground, a height map): see [`HeightGrid`].
    Grid(HeightGrid),
}

/// Heights on a regular grid in {W}: cell (i, j) at x = `x0 + j·cell`, y = `y0 + i·cell`,
/// heights ≥ 0 (the plane z = 0 lies under and around the grid), interpolated bilinearly.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightGrid {
    /// Where the heights came from: `rough` or `heightmap`, as the config names the kind.
    pub kind: &'static str,
    pub x0: f64,
    pub y0: f64,
    /// m.
    pub cell: f64,
    /// Columns (along x) and rows (along y).
    pub columns: usize,
    pub rows: usize,
    /// Row-major: `heights[i * columns + j]`, m.
    pub heights: Vec<f64>,
}

impl HeightGrid {
    /// Height at (x, y), m: bilinear inside the grid, 0 outside it.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let u = (x - self.x0) / self.cell;
        let v = (y - self.y0) / self.cell;
        if !(u >= 0.0 && v >= 0.0 && u <= (self.columns - 1) as f64 && v <= (self.rows - 1) as f64) {
            return 0.0;
        }
        let j = (u.floor() as usize).min(self.columns - 2);
        let i = (v.floor() as usize).min(self.rows - 2);
        let (fu, fv) = (u - j as f64, v - i as f64);
        let h = |i: usize, j: usize| self.heights[i * self.columns + j];
        let low = h(i, j) * (1.0 - fu) + h(i, j + 1) * fu;
        let high = h(i + 1, j) * (1.0 - fu) + h(i + 1, j + 1) * fu;
        low * (1.0 - fv) + high * fv
    }

    /// Rough ground over `x_range` × `y_range` (m): smooth random heights with peak-to-peak
    /// `amplitude` (m) and features `correlation` (m) apart, sampled every `cell` (m), from
    /// `seed` only (the same ground on every machine). Value noise: random heights on a lattice
    /// `correlation` apart, blended with a smoothstep; the outermost `correlation` fades to 0 so
    /// the grid meets the plane around it without a ledge.
    pub fn rough(
        x_range: [f64; 2],
        y_range: [f64; 2],
        cell: f64,
        amplitude: f64,
        correlation: f64,
        seed: u64,
    ) -> HeightGrid {
        let columns = ((x_range[1] - x_range[0]) / cell).round() as usize + 1;
        let rows = ((y_range[1] - y_range[0]) / cell).round() as usize + 1;
        let lattice_x = ((x_range[1] - x_range[0]) / correlation).ceil() as usize + 2;
        let lattice_y = ((y_range[1] - y_range[0]) / correlation).ceil() as usize + 2;
        let mut rng = SplitMix64::new(seed);
        let lattice: Vec<f64> = (0..lattice_x * lattice_y).map(|_| rng.next_f64()).collect();
        let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
        let mut heights = Vec::with_capacity(rows * columns);
        for i in 0..rows {
            for j in 0..columns {
                let (dx, dy) = (j as f64 * cell, i as f64 * cell);
                let (u, v) = (dx / correlation, dy / correlation);
                let (lj, li) = (u.floor() as usize, v.floor() as usize);
                let (fu, fv) = (smooth(u - lj as f64), smooth(v - li as f64));
                let at =
                    |a: usize, b: usize| lattice[(li + a).min(lattice_y - 1) * lattice_x + (lj + b).min(lattice_x - 1)];
                let noise =
                    (at(0, 0) * (1.0 - fu) + at(0, 1) * fu) * (1.0 - fv) + (at(1, 0) * (1.0 - fu) + at(1, 1) * fu) * fv;
                let edge = [dx, x_range[1] - x_range[0] - dx, dy, y_range[1] - y_range[0] - dy]
                    .into_iter()
                    .fold(f64::INFINITY, f64::min);
                let fade = smooth((edge / correlation).clamp(0.0, 1.0));
                heights.push(amplitude * noise * fade);
            }
        }
        HeightGrid { kind: "rough", x0: x_range[0], y0: y_range[0], cell, columns, rows, heights }
    }

    /// Largest height, m.
    pub fn max_height(&self) -> f64 {
        self.heights.iter().copied().fold(0.0, f64::max)
    }
}

/// A region of the ground with its own friction (ice, wet tiles): x and y ranges in {W}, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionPatch {
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub friction: f64,
}

impl FrictionPatch {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (self.x[0]..=self.x[1]).contains(&x) && (self.y[0]..=self.y[1]).contains(&y)
    }
}

/// The ground: shape, friction and friction patches.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    pub shape: TerrainShape,
    /// Coulomb friction of the feet on the ground outside the patches.
    pub friction: f64,
    /// Later patches win where they overlap.
    pub patches: Vec<FrictionPatch>,
}

impl Terrain {
    /// The paper's ground: flat, one friction.
    pub fn flat(friction: f64) -> Terrain {
        Terrain { shape: TerrainShape::Flat, friction, patches: Vec::new() }
    }

    /// The kind's name, as the config file spells it.
    pub fn kind(&self) -> &'static str {
        match &self.shape {
            TerrainShape::Flat => "flat",
            TerrainShape::Slope { .. } => "slope",
            TerrainShape::Steps { .. } => "steps",
            TerrainShape::Grid(grid) => grid.kind,
        }
    }

    /// Height of the ground at (x, y) in {W}, m.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        match &self.shape {
            TerrainShape::Flat => 0.0,
            TerrainShape::Slope { angle, heading } => angle.tan() * (x * heading.cos() + y * heading.sin()),
            TerrainShape::Steps { height, depth, distance, count } => {
                let climbed =
                    if x < *distance { 0 } else { (((x - distance) / depth).floor() as usize + 1).min(*count) };
                if *height >= 0.0 {
                    climbed as f64 * height
                } else {
                    (*count - climbed) as f64 * -height
                }
            }
            TerrainShape::Grid(grid) => grid.height(x, y),
        }
    }

    /// The ground's upward unit normal at (x, y) in {W} (from the height's slope, over ±1 mm).
    pub fn normal(&self, x: f64, y: f64) -> nalgebra::Vector3<f64> {
        let e = 1e-3;
        let dx = (self.height(x + e, y) - self.height(x - e, y)) / (2.0 * e);
        let dy = (self.height(x, y + e) - self.height(x, y - e)) / (2.0 * e);
        nalgebra::Vector3::new(-dx, -dy, 1.0).normalize()
    }

    /// Height of a sphere's centre of radius `r` (m) resting on the ground at (x, y): exact on a
    /// plane, the local plane's elsewhere.
    pub fn resting_centre_height(&self, x: f64, y: f64, r: f64) -> f64 {
        self.height(x, y) + r / self.normal(x, y).z
    }

    /// The friction coefficient at (x, y).
    pub fn friction_at(&self, x: f64, y: f64) -> f64 {
        self.patches.iter().rev().find(|p| p.contains(x, y)).map_or(self.friction, |p| p.friction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slope_rises_along_its_heading_and_its_normal_tilts_by_its_angle() {
        let t =
            Terrain { shape: TerrainShape::Slope { angle: 10f64.to_radians(), heading: 0.0 }, ..Terrain::flat(0.9) };
        assert!((t.height(1.0, 5.0) - 10f64.to_radians().tan()).abs() < 1e-12);
        assert!((t.normal(0.3, 0.0).z - 10f64.to_radians().cos()).abs() < 1e-9);
        // A ball on a 10° plane rests with its centre r / cos 10° above the plane under it.
        assert!((t.resting_centre_height(0.0, 0.0, 0.02) - 0.02 / 10f64.to_radians().cos()).abs() < 1e-9);
        let sideways = Terrain { shape: TerrainShape::Slope { angle: 0.1, heading: std::f64::consts::FRAC_PI_2 }, ..t };
        assert!(sideways.height(1.0, 0.0).abs() < 1e-12 && sideways.height(0.0, 1.0) > 0.0);
    }

    #[test]
    fn steps_up_and_down_have_their_heights_at_each_tread() {
        let up = Terrain {
            shape: TerrainShape::Steps { height: 0.02, depth: 0.2, distance: 0.3, count: 3 },
            ..Terrain::flat(0.9)
        };
        let got: Vec<f64> = [0.0, 0.31, 0.51, 0.71, 5.0].iter().map(|&x| up.height(x, 0.0)).collect();
        assert_eq!(got, vec![0.0, 0.02, 0.04, 0.06, 0.06]);
        let down = Terrain {
            shape: TerrainShape::Steps { height: -0.02, depth: 0.2, distance: 0.3, count: 2 },
            ..Terrain::flat(0.9)
        };
        let got: Vec<f64> = [0.0, 0.31, 0.51].iter().map(|&x| down.height(x, 0.0)).collect();
        assert_eq!(got, vec![0.04, 0.02, 0.0]);
    }

    #[test]
    fn rough_ground_is_the_seeds_within_its_amplitude_and_fades_at_its_edges() {
        let a = HeightGrid::rough([-1.0, 3.0], [-1.0, 1.0], 0.01, 0.02, 0.2, 7);
        assert_eq!(a, HeightGrid::rough([-1.0, 3.0], [-1.0, 1.0], 0.01, 0.02, 0.2, 7));
        assert_ne!(a, HeightGrid::rough([-1.0, 3.0], [-1.0, 1.0], 0.01, 0.02, 0.2, 8));
        assert_eq!((a.columns, a.rows), (401, 201));
        let (lo, hi) = a.heights.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &h| (lo.min(h), hi.max(h)));
        assert!(lo >= 0.0 && hi <= 0.02 && hi > 0.01, "{lo} {hi}");
        assert_eq!(a.height(-1.0, 0.0), 0.0);
        assert_eq!(a.height(2.0, -1.0), 0.0);
        assert_eq!(a.height(-2.0, 0.0), 0.0);
        // Bilinear between grid points: the value at a grid point is the grid's.
        assert!((a.height(-1.0 + 0.5, -1.0 + 0.7) - a.heights[70 * 401 + 50]).abs() < 1e-12);
    }

    #[test]
    fn friction_patches_cover_their_rectangles_later_ones_on_top() {
        let mut t = Terrain::flat(0.9);
        t.patches.push(FrictionPatch { x: [0.0, 1.0], y: [-1.0, 1.0], friction: 0.2 });
        t.patches.push(FrictionPatch { x: [0.5, 0.6], y: [-1.0, 1.0], friction: 0.5 });
        assert_eq!([t.friction_at(-0.1, 0.0), t.friction_at(0.2, 0.0), t.friction_at(0.55, 0.0)], [0.9, 0.2, 0.5]);
    }
}
