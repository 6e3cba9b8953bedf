//! The world beyond the robot in the viewer: the terrain as a mesh (steps as boxes), the
//! friction patches as tinted tiles on it, and each push as an arrow at the body with an event.
//!
//! The pushes are the config's schedule ([`WorldConfig::push_schedule`]), the same ticks and the
//! same vectors the physics applies: a heading-frame push is turned with the truth's yaw at its
//! tick, as the physics turns it.

use nalgebra::{UnitQuaternion, Vector3};
use quadvtc_shared::world::pushes::ScheduledPush;
use quadvtc_shared::world::terrain::{Terrain, TerrainShape};
use quadvtc_shared::world::WorldConfig;

/// How long an arrow stays drawn after its push, s.
const ARROW_S: f64 = 1.0;
/// Arrow length per m/s of Δv, m.
const ARROW_M_PER_MPS: f32 = 0.3;
/// The mesh's cell, m, and the region drawn when the terrain has no extent of its own.
const MESH_CELL: f64 = 0.02;
const REGION_X: [f64; 2] = [-1.0, 4.0];
const REGION_Y: [f64; 2] = [-1.0, 1.0];

/// What the viewer draws of the world.
pub struct WorldDrawing {
    pub terrain: Terrain,
    /// The payload: mass (kg) and where it sits in the body frame (m).
    pub payload: (f64, [f64; 3]),
    /// What the world is, in words (terrain, friction, payload, scales, pushes).
    pub description: String,
    pushes: Vec<ScheduledPush>,
    next: usize,
    /// The simulated mass (URDF × `physics.mass_scale` + payload), kg: an impulse's Δv.
    mass: f64,
    /// When the arrow drawn last is to be cleared, s.
    clear_at: Option<f64>,
}

/// A push to draw: where, which way, what to say.
pub struct PushMark {
    pub origin: [f32; 3],
    pub vector: [f32; 3],
    pub text: String,
}

impl WorldDrawing {
    pub fn new(world: &WorldConfig, dt: f64, mass: f64) -> WorldDrawing {
        let horizon = quadvtc_shared::config::MAX_DURATION_S;
        let pushes = world.pushes.len();
        let random = world.random_pushes.map_or("none".to_string(), |r| {
            format!("every {} s from {} s, up to {} m/s per axis (seed {})", r.interval, r.start, r.max_dv, r.seed)
        });
        let description = format!(
            "# The world\n\n- terrain: {} (μ {})\n- friction patches: {}\n- payload: {} kg at {:?} m (body frame)\n- simulated mass: {mass:.3} kg\n- scripted pushes: {pushes}\n- random pushes: {random}\n",
            world.terrain.kind(),
            world.terrain.friction,
            world.terrain.patches.len(),
            world.payload.mass,
            world.payload.offset,
        );
        WorldDrawing {
            terrain: world.terrain.clone(),
            payload: (world.payload.mass, world.payload.offset),
            description,
            pushes: world.push_schedule(horizon, dt),
            next: 0,
            mass,
            clear_at: None,
        }
    }

    /// The pushes of `tick` (the body at `position` with `attitude`), summed as the physics sums them.
    pub fn push_at(
        &mut self,
        tick: u64,
        time: f64,
        position: [f64; 3],
        attitude: &UnitQuaternion<f64>,
    ) -> Option<PushMark> {
        let mut total = Vector3::zeros();
        let mut any = false;
        while self.next < self.pushes.len() && self.pushes[self.next].tick <= tick {
            let push = self.pushes[self.next].push;
            self.next += 1;
            total += Vector3::from(push.world_dv(attitude.euler_angles().2, self.mass));
            any = true;
        }
        if !any {
            return None;
        }
        self.clear_at = Some(time + ARROW_S);
        let v = total.map(|x| x as f32 * ARROW_M_PER_MPS);
        Some(PushMark {
            origin: position.map(|x| x as f32),
            vector: [v.x, v.y, v.z],
            text: format!("push: Δv ({:.2}, {:.2}, {:.2}) m/s", total.x, total.y, total.z),
        })
    }

    /// Whether the last arrow is due to be cleared at `time`.
    pub fn clear_due(&mut self, time: f64) -> bool {
        match self.clear_at {
            Some(t) if time >= t => {
                self.clear_at = None;
                true
            }
            _ => false,
        }
    }
}

fn colour_of(height: f64, lo: f64, hi: f64) -> rerun::Color {
    let s = if hi > lo { ((height - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.5 };
    rerun::Color::from_rgb((110.0 + 100.0 * s) as u8, (150.0 + 60.0 * s) as u8, (110.0 - 40.0 * s) as u8)
}

/// The terrain as rerun geometry: `None` on flat ground (the ground grid shows it).
pub fn terrain_mesh(terrain: &Terrain) -> Option<rerun::Mesh3D> {
    let (xr, yr) = match &terrain.shape {
        TerrainShape::Flat | TerrainShape::Steps { .. } => return None,
        TerrainShape::Slope { .. } => (REGION_X, REGION_Y),
        TerrainShape::Grid(g) => {
            ([g.x0, g.x0 + (g.columns - 1) as f64 * g.cell], [g.y0, g.y0 + (g.rows - 1) as f64 * g.cell])
        }
    };
    // At most ~250 000 vertices, however fine the grid.
    let cell = MESH_CELL.max(((xr[1] - xr[0]) * (yr[1] - yr[0]) / 250_000.0).sqrt());
    let (nx, ny) = (((xr[1] - xr[0]) / cell) as usize + 1, ((yr[1] - yr[0]) / cell) as usize + 1);
    let heights: Vec<f64> = (0..ny)
        .flat_map(|i| (0..nx).map(move |j| (i, j)))
        .map(|(i, j)| terrain.height(xr[0] + j as f64 * cell, yr[0] + i as f64 * cell))
        .collect();
    let (lo, hi) = heights.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &h| (lo.min(h), hi.max(h)));
    let mut positions = Vec::with_capacity(nx * ny);
    let mut colors = Vec::with_capacity(nx * ny);
    for i in 0..ny {
        for j in 0..nx {
            let h = heights[i * nx + j];
            positions.push([(xr[0] + j as f64 * cell) as f32, (yr[0] + i as f64 * cell) as f32, h as f32]);
            colors.push(colour_of(h, lo, hi));
        }
    }
    let mut triangles = Vec::with_capacity(2 * (nx - 1) * (ny - 1));
    for i in 0..ny - 1 {
        for j in 0..nx - 1 {
            let a = (i * nx + j) as u32;
            let (b, c, d) = (a + 1, a + nx as u32, a + nx as u32 + 1);
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    Some(rerun::Mesh3D::new(positions).with_triangle_indices(triangles).with_vertex_colors(colors))
}

/// Steps as boxes (their treads to the terrain's reach in x, ±1 m in y).
pub fn step_boxes(terrain: &Terrain) -> Option<rerun::Boxes3D> {
    let TerrainShape::Steps { height, depth, distance, count } = terrain.shape else { return None };
    let mut centres = Vec::new();
    let mut halves = Vec::new();
    let mut tread = |x0: f64, x1: f64, top: f64| {
        centres.push([((x0 + x1) / 2.0) as f32, 0.0, (top / 2.0) as f32]);
        halves.push([((x1 - x0) / 2.0) as f32, 1.0, (top / 2.0) as f32]);
    };
    if height > 0.0 {
        for k in 0..count {
            let x0 = distance + k as f64 * depth;
            let x1 = if k + 1 == count { x0 + depth.max(2.0) } else { x0 + depth };
            tread(x0, x1, (k + 1) as f64 * height);
        }
    } else {
        tread(REGION_X[0], distance, count as f64 * -height);
        for k in 1..count {
            let x0 = distance + (k - 1) as f64 * depth;
            tread(x0, x0 + depth, (count - k) as f64 * -height);
        }
    }
    Some(
        rerun::Boxes3D::from_centers_and_half_sizes(centres, halves)
            .with_colors([rerun::Color::from_rgb(150, 140, 120)])
            .with_fill_mode(rerun::FillMode::Solid),
    )
}

/// The friction patches as tiles 1 mm over the terrain at their centres, bluer the slipperier.
pub fn patch_tiles(terrain: &Terrain) -> Option<rerun::Boxes3D> {
    if terrain.patches.is_empty() {
        return None;
    }
    let mut centres = Vec::new();
    let mut halves = Vec::new();
    let mut colors = Vec::new();
    for p in &terrain.patches {
        let (cx, cy) = ((p.x[0] + p.x[1]) / 2.0, (p.y[0] + p.y[1]) / 2.0);
        centres.push([cx as f32, cy as f32, (terrain.height(cx, cy) + 0.001) as f32]);
        halves.push([((p.x[1] - p.x[0]) / 2.0) as f32, ((p.y[1] - p.y[0]) / 2.0) as f32, 0.0005]);
        let grip = (p.friction / terrain.friction.max(1e-6)).clamp(0.0, 1.0);
        colors.push(rerun::Color::from_unmultiplied_rgba(60, (120.0 + 100.0 * grip) as u8, 230, 140));
    }
    Some(
        rerun::Boxes3D::from_centers_and_half_sizes(centres, halves)
            .with_colors(colors)
            .with_fill_mode(rerun::FillMode::Solid),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadvtc_shared::world::pushes::{Push, PushAmount, PushFrame};

    #[test]
    fn a_heading_frame_push_is_drawn_turned_by_the_yaw_at_its_tick() {
        let mut world = WorldConfig::paper(0.9);
        world.pushes.push(Push { at: 1.0, amount: PushAmount::Velocity([1.0, 0.0, 0.0]), frame: PushFrame::Heading });
        let mut d = WorldDrawing::new(&world, 0.001, 2.0);
        let yawed = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!(d.push_at(999, 0.999, [0.0; 3], &yawed).is_none());
        let mark = d.push_at(1000, 1.0, [0.5, 0.0, 0.2], &yawed).unwrap();
        assert!(mark.vector[0].abs() < 1e-6 && (mark.vector[1] - ARROW_M_PER_MPS).abs() < 1e-6, "{:?}", mark.vector);
        assert!(!d.clear_due(1.5) && d.clear_due(2.0));
    }

    #[test]
    fn each_terrain_is_drawn_with_its_own_geometry() {
        let flat = Terrain::flat(0.9);
        assert!(terrain_mesh(&flat).is_none() && step_boxes(&flat).is_none() && patch_tiles(&flat).is_none());
        let slope = Terrain { shape: TerrainShape::Slope { angle: 0.1, heading: 0.0 }, ..flat.clone() };
        assert!(terrain_mesh(&slope).is_some());
        let steps =
            Terrain { shape: TerrainShape::Steps { height: 0.02, depth: 0.3, distance: 0.2, count: 3 }, ..flat };
        assert!(step_boxes(&steps).is_some());
    }
}
