//! The live parameters' messages: the change a node applied (for the viewer) and the
//! request-response of `quadvtc param` with a node.

use super::{fixed_text, text_of, Header};
use iceoryx2::prelude::*;

/// estimator, planner, controller → viewer: a parameter change a node applied (`params.log`'s
/// line, as a sample). Texts as the config file writes them.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadvtc::ParamChangeEvent")]
pub struct ParamChangeEvent {
    pub header: Header,
    /// 0 estimator, 1 planner, 2 controller.
    pub owner: u32,
    /// 0 live, 1 scripted.
    pub source: u32,
    pub key: [u8; 64],
    pub old: [u8; 64],
    pub new: [u8; 64],
}

impl Default for ParamChangeEvent {
    fn default() -> Self {
        ParamChangeEvent { header: Header::default(), owner: 0, source: 0, key: [0; 64], old: [0; 64], new: [0; 64] }
    }
}

impl ParamChangeEvent {
    pub fn from_change(c: &crate::run::params::ParamChange) -> Self {
        ParamChangeEvent {
            header: Header::default(),
            owner: crate::run::params::Owner::ALL.iter().position(|o| *o == c.owner).unwrap_or(0) as u32,
            source: (c.source == crate::run::params::ChangeSource::Script) as u32,
            key: fixed_text(&c.key),
            old: fixed_text(&c.old),
            new: fixed_text(&c.new),
        }
    }

    /// As the viewer's event line says it.
    pub fn describe(&self) -> String {
        let owner = crate::run::params::Owner::ALL.get(self.owner as usize).map(|o| o.name()).unwrap_or("?");
        let source = if self.source == 1 { "scripted" } else { "live" };
        format!(
            "{source} parameter change ({owner}): {} {} → {}",
            text_of(&self.key),
            text_of(&self.old),
            text_of(&self.new)
        )
    }
}

/// What a `quadvtc param` client asks a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamOp {
    List,
    Get,
    Set,
}

/// `quadvtc param` → estimator, planner, controller (request-response).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadvtc::ParamRequest")]
pub struct ParamRequest {
    /// 0 list, 1 get, 2 set.
    pub op: u32,
    pub key: [u8; 64],
    /// TOML value text (set).
    pub value: [u8; 128],
}

impl Default for ParamRequest {
    fn default() -> Self {
        ParamRequest { op: 0, key: [0; 64], value: [0; 128] }
    }
}

impl ParamRequest {
    pub fn new(op: ParamOp, key: &str, value: &str) -> Self {
        let op = match op {
            ParamOp::List => 0,
            ParamOp::Get => 1,
            ParamOp::Set => 2,
        };
        ParamRequest { op, key: fixed_text(key), value: fixed_text(value) }
    }

    /// The operation (an unknown one reads as a list: it changes nothing).
    pub fn op(&self) -> ParamOp {
        match self.op {
            1 => ParamOp::Get,
            2 => ParamOp::Set,
            _ => ParamOp::List,
        }
    }
}

/// The node's answer: accepted (1) or refused (0), and the text to show.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadvtc::ParamResponse")]
pub struct ParamResponse {
    pub ok: u32,
    pub text: [u8; 2048],
}

impl Default for ParamResponse {
    fn default() -> Self {
        ParamResponse { ok: 0, text: [0; 2048] }
    }
}

impl ParamResponse {
    pub fn new(ok: bool, text: &str) -> Self {
        ParamResponse { ok: ok as u32, text: fixed_text(text) }
    }
}
