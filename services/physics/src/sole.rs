//! A foot sphere's sole: the point of the sphere below its centre along {W} z, which is where it
//! touches level ground. A sphere that rolls without sliding moves its centre by `r·Δφ` while its
//! sole does not slide; what the sole's material point travels while in contact is the foot's
//! slide, the skid that friction resists (docs/robustness.md, "Slip").
//!
//! The travel is taken from the foot's poses, step by step: the material point at the sole before
//! a step, carried by the foot's motion over the step. From poses rather than velocities, so that
//! it holds where an engine moves bodies without a velocity (rapier's position correction of
//! penetrating contacts).

use nalgebra::{Rotation3, Vector3};

/// A foot sphere's pose: its centre, m in {W}, and the orientation of the body it is on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootPose {
    pub centre: Vector3<f64>,
    pub rotation: Rotation3<f64>,
}

impl Default for FootPose {
    fn default() -> Self {
        FootPose { centre: Vector3::zeros(), rotation: Rotation3::identity() }
    }
}

/// How far the material point at the sole of a sphere of `radius` m moved from pose `before` to
/// pose `after`, m in {W}.
pub fn sole_step(before: &FootPose, after: &FootPose, radius: f64) -> Vector3<f64> {
    let down = Vector3::new(0.0, 0.0, -radius);
    let in_foot = before.rotation.inverse() * down;
    after.centre + after.rotation * in_foot - (before.centre + down)
}

/// Each foot's sole travel summed over the run, m in {W} (an odometer: only its change over an
/// interval means anything).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoleTravel {
    pub travel: [Vector3<f64>; 4],
    last: [FootPose; 4],
    radii: [f64; 4],
}

impl SoleTravel {
    /// For spheres of `radii` m; it counts from the poses given to [`SoleTravel::start_at`].
    pub fn new(radii: [f64; 4]) -> Self {
        SoleTravel { travel: [Vector3::zeros(); 4], last: [FootPose::default(); 4], radii }
    }

    /// Count from the feet's poses `start` (once the engine has put the robot in its start pose),
    /// with nothing travelled yet.
    pub fn start_at(&mut self, start: [FootPose; 4]) {
        self.travel = [Vector3::zeros(); 4];
        self.last = start;
    }

    /// Add the step to the feet's poses `now`.
    pub fn advance(&mut self, now: [FootPose; 4]) {
        for (i, pose) in now.iter().enumerate() {
            self.travel[i] += sole_step(&self.last[i], pose, self.radii[i]);
        }
        self.last = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, y: f64, axis: Vector3<f64>, angle: f64) -> FootPose {
        FootPose { centre: Vector3::new(x, y, 0.02), rotation: Rotation3::from_scaled_axis(axis * angle) }
    }

    #[test]
    fn a_sphere_rolling_without_sliding_has_a_still_sole() {
        // Rolling along +x by φ about +y: the centre moves r·φ, the sole stays where it was (to
        // second order in φ: a step's turn is small).
        let (r, phi) = (0.02, 1e-3);
        let step = sole_step(&pose(0.0, 0.0, Vector3::y(), 0.3), &pose(r * phi, 0.0, Vector3::y(), 0.3 + phi), r);
        assert!(step.xy().norm() < 1e-3 * r * phi, "{step}");
        // Along +y the roll is about −x.
        let step = sole_step(&pose(0.0, 0.0, Vector3::x(), 0.0), &pose(0.0, r * phi, Vector3::x(), -phi), r);
        assert!(step.xy().norm() < 1e-3 * r * phi, "{step}");
    }

    #[test]
    fn a_sliding_sphere_slides_by_its_centre_and_a_turn_in_place_slides_its_sole_back() {
        let a = pose(0.0, 0.0, Vector3::z(), 0.0);
        let step = sole_step(&a, &pose(0.001, -0.002, Vector3::z(), 0.5), 0.02);
        assert!((step - Vector3::new(0.001, -0.002, 0.0)).norm() < 1e-15, "{step}");
        // Turning by φ about y with the centre still: the sole moves back by r·sin φ.
        let mut travel = SoleTravel::new([0.02; 4]);
        travel.start_at([a; 4]);
        travel.advance([pose(0.0, 0.0, Vector3::y(), 0.01); 4]);
        assert!((travel.travel[3].x + 0.02 * 0.01f64.sin()).abs() < 1e-15, "{}", travel.travel[3]);
    }
}
