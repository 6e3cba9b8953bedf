//! The paper's math: D-H kinematics and IK (eq. 1–19), quintic feet and the gait schedule (eq.
//! 20–27), the Monte Carlo workspace, the leg-vector posture loop (eq. 28–31) and the PD law (eq.
//! 32–34), with the seeded random numbers the workspace draws.

pub mod kinematics;
pub mod posture;
pub mod rng;
pub mod trajectory;
pub mod vtc;
pub mod workspace;
