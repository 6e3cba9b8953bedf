//! Conversions between SI (inside the code) and the paper's units (at the edges).

/// Millimetres to metres.
pub fn mm_to_m(mm: f64) -> f64 {
    mm * 1e-3
}

/// Metres to millimetres.
pub fn m_to_mm(m: f64) -> f64 {
    m * 1e3
}

/// Degrees to radians.
pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}

/// Radians to degrees.
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}
