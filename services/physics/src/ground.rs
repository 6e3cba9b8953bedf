//! The terrain in rapier: colliders built from the world's [`Terrain`] with rapier's own shapes
//! (a half-space for flat and sloped ground, boxes for steps, a `HeightField` for rough ground
//! and height maps), and the friction of each place through a contact-modification hook.
//!
//! Frames: {W}, z up. rapier's height field is y up with its rows along its z axis; it is
//! turned +90° about x so that its y is {W}'s z, which puts its row index along −y: row `i` of
//! the field is row `rows − 1 − i` of the [`HeightGrid`] (whose rows run along +y).

use quadvtc_shared::world::terrain::{HeightGrid, Terrain, TerrainShape};
use rapier3d::geometry::Array2;
use rapier3d::prelude::*;

/// Half the width of the steps' boxes (across the walking direction) and how far the last
/// tread and the top platform reach, m: the run never walks off them.
const STEPS_REACH: f64 = 100.0;

/// Add the terrain's colliders to `colliders` (each with `groups`, and with the contact hook on
/// when `hooked`), returning their handles.
pub fn add_terrain(
    colliders: &mut ColliderSet,
    terrain: &Terrain,
    groups: InteractionGroups,
    hooked: bool,
) -> Vec<ColliderHandle> {
    let hooks = if hooked { ActiveHooks::MODIFY_SOLVER_CONTACTS } else { ActiveHooks::empty() };
    let mut add = |builder: ColliderBuilder| {
        colliders.insert(builder.friction(terrain.friction).collision_groups(groups).active_hooks(hooks))
    };
    let mut handles = Vec::new();
    match &terrain.shape {
        TerrainShape::Flat => handles.push(add(ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z)))),
        TerrainShape::Slope { angle, heading } => {
            // z = tan(angle)·(x cos(heading) + y sin(heading)): the plane through the origin.
            let n = Vector::new(-angle.sin() * heading.cos(), -angle.sin() * heading.sin(), angle.cos());
            handles.push(add(ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(n.normalize()))));
        }
        TerrainShape::Steps { height, depth, distance, count } => {
            handles.push(add(ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z))));
            for (centre, half) in tread_boxes(*height, *depth, *distance, *count) {
                handles.push(add(ColliderBuilder::cuboid(half.x, half.y, half.z)
                    .translation(Vector::new(centre.x, centre.y, centre.z))));
            }
        }
        TerrainShape::Grid(grid) => {
            handles.push(add(ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z))));
            handles.push(add(height_field(grid)));
        }
    }
    handles
}

/// The steps' treads as boxes from z = 0 up to each tread's height, side by side along x: each
/// one's centre and half extents, {W}, m (shared with the MuJoCo model).
pub fn tread_boxes(
    height: f64,
    depth: f64,
    distance: f64,
    count: usize,
) -> Vec<(nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)> {
    let mut boxes = Vec::new();
    let mut tread = |x0: f64, x1: f64, top: f64| {
        let half = nalgebra::Vector3::new((x1 - x0) / 2.0, STEPS_REACH, top / 2.0);
        boxes.push((nalgebra::Vector3::new((x0 + x1) / 2.0, 0.0, top / 2.0), half));
    };
    let n = count;
    if height > 0.0 {
        for k in 0..n {
            let x0 = distance + k as f64 * depth;
            let x1 = if k + 1 == n { distance + STEPS_REACH } else { x0 + depth };
            tread(x0, x1, (k + 1) as f64 * height);
        }
    } else {
        tread(distance - STEPS_REACH, distance, n as f64 * -height);
        for k in 1..n {
            let x0 = distance + (k - 1) as f64 * depth;
            tread(x0, x0 + depth, (n - k) as f64 * -height);
        }
    }
    boxes
}

/// The grid as a rapier height field, placed in {W} (see the module documentation).
fn height_field(grid: &HeightGrid) -> ColliderBuilder {
    let (rows, columns) = (grid.rows, grid.columns);
    let heights = Array2::from_fn(rows, columns, |i, j| grid.heights[(rows - 1 - i) * columns + j]);
    let size_x = (columns - 1) as f64 * grid.cell;
    let size_y = (rows - 1) as f64 * grid.cell;
    let centre = Vector::new(grid.x0 + size_x / 2.0, grid.y0 + size_y / 2.0, 0.0);
    ColliderBuilder::heightfield_with_flags(
        heights,
        Vector::new(size_x, 1.0, size_y),
        HeightFieldFlags::FIX_INTERNAL_EDGES,
    )
    .position(Pose::from_parts(centre, Rotation::from_rotation_x(std::f64::consts::FRAC_PI_2)))
}

/// Sets each contact's friction to the terrain's at the contact point (patches and the
/// terrain's own friction over the feet's).
pub struct FrictionOfPlace {
    pub terrain: Terrain,
}

impl PhysicsHooks for FrictionOfPlace {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        if let Some(manifold) = context.rigid_mut() {
            if let Some(contact) = manifold.solver_contacts.first() {
                let p = contact.anchor1;
                *manifold.friction = self.terrain.friction_at(p.x, p.y);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lone ball resting on `terrain` at (x, y): its centre's height after 1 s, m.
    fn ball_rests_at(terrain: &Terrain, x: f64, y: f64, r: f64) -> f64 {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let z0 = terrain.resting_centre_height(x, y, r) + 0.002;
        let ball = bodies
            .insert(RigidBodyBuilder::dynamic().translation(Vector::new(x, y, z0)).lock_rotations().can_sleep(false));
        colliders.insert_with_parent(ColliderBuilder::ball(r).friction(10.0), ball, &mut bodies);
        add_terrain(&mut colliders, terrain, InteractionGroups::all(), false);
        let (mut pipeline, params) = (PhysicsPipeline::new(), IntegrationParameters::default());
        let (mut islands, mut broad, mut narrow) = (IslandManager::new(), DefaultBroadPhase::new(), NarrowPhase::new());
        let (mut impulse, mut multibody, mut soft, mut ccd) =
            (ImpulseJointSet::new(), MultibodyJointSet::new(), SoftBodySet::new(), CCDSolver::new());
        for _ in 0..60 {
            pipeline.step(
                Vector::new(0.0, 0.0, -9.81),
                &params,
                &mut islands,
                &mut broad,
                &mut narrow,
                &mut bodies,
                &mut colliders,
                &mut impulse,
                &mut multibody,
                &mut soft,
                &mut ccd,
                &(),
                &(),
            );
        }
        bodies[ball].translation().z
    }

    #[test]
    fn a_ball_rests_on_each_terrain_where_its_height_says() {
        let flat = Terrain::flat(0.9);
        for shape in [
            TerrainShape::Flat,
            TerrainShape::Slope { angle: 10f64.to_radians(), heading: 0.0 },
            TerrainShape::Slope { angle: -20f64.to_radians(), heading: 1.0 },
            TerrainShape::Steps { height: 0.03, depth: 0.2, distance: 0.1, count: 2 },
            TerrainShape::Steps { height: -0.03, depth: 0.2, distance: 0.1, count: 2 },
        ] {
            let t = Terrain { shape, ..flat.clone() };
            for (x, y) in [(0.0, 0.0), (0.2, 0.1), (-0.3, 0.4), (0.35, -0.2)] {
                let z = ball_rests_at(&t, x, y, 0.012);
                let expected = t.resting_centre_height(x, y, 0.012);
                assert!((z - expected).abs() < 5e-4, "{t:?} at ({x}, {y}): {z} against {expected}");
            }
        }
    }
}
