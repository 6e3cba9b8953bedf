//! The extent of an STL mesh (binary or ASCII), to size a contact sphere for a foot whose only
//! collision geometry is a mesh. Nothing else of a mesh is read.

use nalgebra::Vector3;
use std::path::Path;

/// The axis-aligned bounds (min, max) of the mesh's vertices in its own frame, m, times `scale`;
/// `None` for a file that cannot be read or is not an STL.
pub fn stl_bounds(path: &Path, scale: Vector3<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let bytes = std::fs::read(path).ok()?;
    let mut points: Vec<Vector3<f64>> = Vec::new();
    let binary_count = bytes.get(80..84).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    match binary_count {
        Some(n) if bytes.len() == 84 + 50 * n && n > 0 => {
            for t in 0..n {
                let triangle = &bytes[84 + 50 * t..84 + 50 * t + 50];
                for v in 0..3 {
                    let at = 12 + 12 * v;
                    let f = |k: usize| {
                        f32::from_le_bytes([
                            triangle[at + 4 * k],
                            triangle[at + 4 * k + 1],
                            triangle[at + 4 * k + 2],
                            triangle[at + 4 * k + 3],
                        ]) as f64
                    };
                    points.push(Vector3::new(f(0), f(1), f(2)));
                }
            }
        }
        _ => {
            let text = std::str::from_utf8(&bytes).ok()?;
            for line in text.lines() {
                let mut words = line.split_whitespace();
                if words.next() == Some("vertex") {
                    let v: Vec<f64> = words.filter_map(|w| w.parse().ok()).collect();
                    if v.len() == 3 {
                        points.push(Vector3::new(v[0], v[1], v[2]));
                    }
                }
            }
        }
    }
    let first = points.first()?.component_mul(&scale);
    let (min, max) =
        points.iter().map(|p| p.component_mul(&scale)).fold((first, first), |(lo, hi), p| (lo.inf(&p), hi.sup(&p)));
    (min.iter().chain(max.iter()).all(|c| c.is_finite())).then_some((min, max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_and_ascii_stl_give_their_bounds() {
        let dir = std::env::temp_dir().join(format!("quadvtc-stl-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let triangle = [[0.0f32, 0.0, 0.0], [0.02, 0.0, -0.01], [0.0, 0.03, 0.01]];
        let mut binary = vec![0u8; 80];
        binary.extend(1u32.to_le_bytes());
        binary.extend([0u8; 12]);
        for v in triangle {
            for c in v {
                binary.extend(c.to_le_bytes());
            }
        }
        binary.extend([0u8; 2]);
        std::fs::write(dir.join("b.stl"), &binary).unwrap();
        let (lo, hi) = stl_bounds(&dir.join("b.stl"), Vector3::new(1.0, 1.0, 2.0)).unwrap();
        assert!(
            (lo - Vector3::new(0.0, 0.0, -0.02)).norm() < 1e-7 && (hi - Vector3::new(0.02, 0.03, 0.02)).norm() < 1e-7,
            "{lo} {hi}"
        );
        std::fs::write(dir.join("a.stl"), "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 2 0\nendloop\nendfacet\nendsolid t\n").unwrap();
        assert_eq!(stl_bounds(&dir.join("a.stl"), Vector3::repeat(1.0)).unwrap().1, Vector3::new(1.0, 2.0, 0.0));
        std::fs::write(dir.join("c.stl"), "not a mesh").unwrap();
        assert_eq!(stl_bounds(&dir.join("c.stl"), Vector3::repeat(1.0)), None);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
