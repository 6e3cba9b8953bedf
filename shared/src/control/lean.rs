//! Leaning into a slope: the stance's feet moved so that their middle lies under the centre of
//! mass along gravity, not along the ground's normal.
//!
//! With the posture held parallel to the ground (`control.posture.reference = "terrain"`) and the
//! feet below the hips, the centre of mass, `h_c` above the feet's plane, lies `h_c·tan(slope)`
//! downhill of the feet's middle. On a trot's diagonal pair that puts the weight's line off the
//! support line: gravity turns the body about it, and the stance feet push sideways to catch it,
//! which a slippery slope does not allow (docs/control.md, "Leaning into the slope"). Moving
//! every foot `h_c·tan(slope)` downhill, in the ground frame, takes that away.

use nalgebra::{Rotation3, Vector2, Vector3};

/// Below this tilt of the (low-passed) estimated ground there is no lean, and it comes in fully
/// at twice it, rad. The estimator's plane through the footholds is not level on level ground
/// (up to about 1.5° after a push): that tilt is its error, not a slope, and a lean that followed
/// it would move the feet sideways while the robot recovers.
pub const DEAD_BAND_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;

/// How the lean follows the estimated ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlopeLean {
    /// Time constant of the lean's low-pass on the estimated ground, s. A push or a touch-down
    /// tilts the estimator's fitted plane for a few ticks; a lean that followed it would move
    /// every foot sideways while the robot recovers.
    pub time_constant: f64,
    /// The world's up in the ground frame, low-passed; level (ẑ) before the first tick.
    up_in_ground: Vector3<f64>,
}

impl SlopeLean {
    pub fn new(time_constant: f64) -> Self {
        SlopeLean { time_constant, up_in_ground: Vector3::z() }
    }

    /// The offset to add to every foot point of the stance in the ground frame {G} (x along the
    /// heading, m), for the ground's roll and pitch `(roll, pitch)` about that frame (rad, as
    /// [`crate::control::planner::ground_roll_pitch`] gives them) and the centre of mass
    /// `com_height` (m) above the feet's plane; `dt` the tick, s. It starts from no lean: a
    /// robot started on a slope leans in over the time constant, not in its first tick, when its
    /// feet may not have touched yet and a whole lean can tip it over.
    pub fn offset(&mut self, ground_roll_pitch: (f64, f64), com_height: f64, dt: f64) -> Vector2<f64> {
        let (roll, pitch) = ground_roll_pitch;
        let up = Rotation3::from_euler_angles(roll, pitch, 0.0).inverse() * Vector3::z();
        let old = self.up_in_ground;
        let beta = dt / (self.time_constant + dt);
        let filtered = (old + beta * (up - old)).normalize();
        self.up_in_ground = filtered;
        if filtered.z <= 0.0 {
            return Vector2::zeros();
        }
        // Rounding can put a unit vector's z a hair above 1, where acos is NaN.
        let tilt = filtered.z.min(1.0).acos();
        let share = ((tilt - DEAD_BAND_RAD) / DEAD_BAND_RAD).clamp(0.0, 1.0);
        -filtered.xy() * (share * com_height / filtered.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::planner::ground_roll_pitch;

    const DT: f64 = 1e-3;

    /// The offset once the lean has settled on ground that stays (ten time constants).
    fn settled(lean: &mut SlopeLean, roll_pitch: (f64, f64), h: f64) -> Vector2<f64> {
        let mut shift = Vector2::zeros();
        for _ in 0..(10.0 * lean.time_constant / DT) as usize {
            shift = lean.offset(roll_pitch, h, DT);
        }
        shift
    }

    /// Started on a slope, the lean comes in over its time constant: 63 % of it after one.
    #[test]
    fn started_on_a_slope_it_leans_in_gradually() {
        let a = 10f64.to_radians();
        let mut lean = SlopeLean::new(0.5);
        let first = lean.offset((0.0, -a), 0.2, DT);
        assert!(first.norm() < 0.01 * 0.2 * a.tan(), "{first:?}");
        let mut shift = first;
        for _ in 1..500 {
            shift = lean.offset((0.0, -a), 0.2, DT);
        }
        // After one time constant the low-pass has 63 % of the 10°, past the dead band's ramp.
        assert!((shift.x / (-0.2 * (0.632 * a).tan())).abs() > 0.9 && shift.x < 0.0, "{shift:?}");
    }

    #[test]
    fn on_level_ground_nothing_moves() {
        let mut lean = SlopeLean::new(0.5);
        assert_eq!(lean.offset((0.0, 0.0), 0.2, DT), Vector2::zeros());
    }

    /// Uphill along the heading and across it: the feet move `h_c·tan(slope)` downhill, which is
    /// where the vertical through the centre of mass meets the slope.
    #[test]
    fn on_a_slope_the_feet_move_downhill_by_the_height_times_the_slope() {
        let a = 10f64.to_radians();
        let h = 0.2;
        // Rising along +x (the heading): the ground's normal leans back.
        let mut lean = SlopeLean::new(0.5);
        let up_x = settled(&mut lean, ground_roll_pitch(&Vector3::new(-a.sin(), 0.0, a.cos()), 0.0), h);
        assert!((up_x - Vector2::new(-h * a.tan(), 0.0)).norm() < 1e-5 * h, "{up_x:?}");
        // Rising to the left (+y): the feet move right.
        let mut lean = SlopeLean::new(0.5);
        let up_y = settled(&mut lean, ground_roll_pitch(&Vector3::new(0.0, -a.sin(), a.cos()), 0.0), h);
        assert!((up_y - Vector2::new(0.0, -h * a.tan())).norm() < 1e-5 * h, "{up_y:?}");
        // The same slope met with the robot turned to face +y: it is across the heading now,
        // rising to its right.
        let mut lean = SlopeLean::new(0.5);
        let turned = settled(
            &mut lean,
            ground_roll_pitch(&Vector3::new(-a.sin(), 0.0, a.cos()), std::f64::consts::FRAC_PI_2),
            h,
        );
        assert!((turned - Vector2::new(0.0, h * a.tan())).norm() < 1e-5 * h, "{turned:?}");
    }

    /// A plane tilted 8° for a tenth of the time constant (a push, a touch-down) moves the low-pass
    /// by less than the dead band: no lean. The same tilt held for a third of it does lean, and the
    /// lean goes when the plane comes back.
    #[test]
    fn a_brief_tilt_of_the_fitted_plane_does_not_move_the_feet() {
        let tau = 0.5;
        let h = 0.2;
        let roll = 8f64.to_radians();
        let mut lean = SlopeLean::new(tau);
        let mut shift = Vector2::zeros();
        for _ in 0..(0.1 * tau / DT) as usize {
            shift = lean.offset((roll, 0.0), h, DT);
        }
        assert_eq!(shift, Vector2::zeros());
        for _ in 0..(0.3 * tau / DT) as usize {
            shift = lean.offset((roll, 0.0), h, DT);
        }
        assert!(shift.norm() > 0.1 * h * roll.tan(), "{shift:?}");
        for _ in 0..(10.0 * tau / DT) as usize {
            shift = lean.offset((0.0, 0.0), h, DT);
        }
        assert_eq!(shift, Vector2::zeros());
    }

    /// No lean on ground the estimator tilts by its own error; half of it at 1.5 dead bands, all of
    /// it from two.
    #[test]
    fn the_lean_comes_in_between_one_and_two_dead_bands() {
        let h = 0.2;
        for (tilt, share) in [(0.9 * DEAD_BAND_RAD, 0.0), (1.5 * DEAD_BAND_RAD, 0.5), (2.0 * DEAD_BAND_RAD, 1.0)] {
            let mut lean = SlopeLean::new(0.5);
            let shift = settled(&mut lean, (0.0, -tilt), h);
            assert!((shift.x + share * h * tilt.tan()).abs() < 1e-4 * h, "tilt {tilt}: {shift:?}");
        }
    }
}
