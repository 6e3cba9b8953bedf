//! tools → physics: a push asked for on a running stack (`quadvtc push`), applied at the next
//! tick physics steps. The world's scheduled pushes are the config's (`crate::world::pushes`).

use super::Header;
use iceoryx2::prelude::*;

/// A change of the whole robot's velocity, m/s, in the heading frame (`frame` 0: x along the
/// body's yaw, y to its left, z up) or in {W} (`frame` 1).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::PushRequest")]
pub struct PushRequest {
    pub header: Header,
    pub dv: [f64; 3],
    pub frame: u32,
}

impl PushRequest {
    /// The push it asks for, at `at` s.
    pub fn push(&self, at: f64) -> crate::world::pushes::Push {
        use crate::world::pushes::{Push, PushAmount, PushFrame};
        let frame = if self.frame == 1 { PushFrame::World } else { PushFrame::Heading };
        Push { at, amount: PushAmount::Velocity(self.dv), frame }
    }
}
