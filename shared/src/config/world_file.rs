//! The config's world sections as written (`[terrain]`, `[[terrain.patch]]`, `[[push]]`,
//! `[pushes]`, `[payload]`; mm and degrees) and their checks into a [`WorldConfig`] in SI.

use super::ConfigError;
use crate::world::pushes::{Payload, Push, PushAmount, PushFrame, RandomPushes};
use crate::world::terrain::{FrictionPatch, HeightGrid, Terrain, TerrainShape};
use crate::world::WorldConfig;
use serde::Deserialize;
use std::path::Path;

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTerrain {
    /// `flat` (the default), `slope`, `steps`, `rough` or `heightmap`.
    kind: Option<String>,
    /// Default: `physics.friction`.
    friction: Option<f64>,
    slope: Option<RawSlope>,
    steps: Option<RawSteps>,
    rough: Option<RawRough>,
    heightmap: Option<RawHeightmap>,
    #[serde(default)]
    patch: Vec<RawPatch>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSlope {
    angle_deg: f64,
    #[serde(default)]
    heading_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSteps {
    height_mm: f64,
    depth_mm: f64,
    distance_mm: f64,
    #[serde(default = "one")]
    count: usize,
}

fn one() -> usize {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRough {
    amplitude_mm: f64,
    correlation_mm: f64,
    seed: u64,
    #[serde(default = "default_cell_mm")]
    cell_mm: f64,
    #[serde(default = "default_x_range")]
    x_range_m: [f64; 2],
    #[serde(default = "default_y_range")]
    y_range_m: [f64; 2],
}

fn default_cell_mm() -> f64 {
    10.0
}
fn default_x_range() -> [f64; 2] {
    [-1.0, 7.0]
}
fn default_y_range() -> [f64; 2] {
    [-2.0, 2.0]
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeightmap {
    /// A 16-bit grayscale PNG or a CSV of numbers, relative to the config file.
    file: String,
    cell_mm: f64,
    /// Height per PNG count or per CSV unit, mm.
    height_scale_mm: f64,
    /// {W} x, y of the map's bottom-left cell (the last row's first value), m.
    #[serde(default = "default_origin")]
    origin_m: [f64; 2],
}

fn default_origin() -> [f64; 2] {
    [-1.0, -2.0]
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPatch {
    x_m: [f64; 2],
    y_m: [f64; 2],
    friction: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPush {
    at_s: f64,
    dv_mps: Option<[f64; 3]>,
    impulse_ns: Option<[f64; 3]>,
    /// `heading` (the default) or `world`.
    frame: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRandomPushes {
    push_interval_s: f64,
    max_dv_mps: f64,
    seed: u64,
    /// Default: the end of the start-up stand plus one interval.
    start_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPayload {
    mass_kg: f64,
    #[serde(default)]
    offset_mm: [f64; 3],
}

/// The raw world sections of a file.
pub(super) struct RawWorld<'a> {
    pub terrain: &'a Option<RawTerrain>,
    pub push: &'a [RawPush],
    pub pushes: &'a Option<RawRandomPushes>,
    pub payload: &'a Option<RawPayload>,
}

use super::file::Checker as Check;

/// The world's own checks, beside [`Check`]'s ranges.
trait WorldChecks {
    fn interval(&self, field: &str, v: [f64; 2], lo: f64, hi: f64) -> Result<[f64; 2], ConfigError>;
    fn vector(&self, field: &str, v: [f64; 3], limit: f64, unit: &str) -> Result<[f64; 3], ConfigError>;
}

impl WorldChecks for Check<'_> {
    fn interval(&self, field: &str, v: [f64; 2], lo: f64, hi: f64) -> Result<[f64; 2], ConfigError> {
        self.range(&format!("{field}[0]"), v[0], lo, hi, "m")?;
        self.range(&format!("{field}[1]"), v[1], lo, hi, "m")?;
        if v[1] <= v[0] {
            return Err(
                self.error(field, format!("[{}, {}] is empty: the second value must be the larger", v[0], v[1]))
            );
        }
        Ok(v)
    }

    fn vector(&self, field: &str, v: [f64; 3], limit: f64, unit: &str) -> Result<[f64; 3], ConfigError> {
        for (k, x) in v.iter().enumerate() {
            self.range(&format!("{field}[{k}]"), *x, -limit, limit, unit)?;
        }
        Ok(v)
    }
}

/// Check the world sections. `base` anchors a height map's path; `friction` is
/// `physics.friction`; `startup` and `duration` (s) bound the pushes.
pub(super) fn check_world(
    raw: RawWorld,
    file: &Path,
    friction: f64,
    startup: f64,
    duration: f64,
) -> Result<WorldConfig, ConfigError> {
    let c = Check { file };
    let default = RawTerrain::default();
    let t = raw.terrain.as_ref().unwrap_or(&default);
    let friction = match t.friction {
        Some(f) => c.range("terrain.friction", f, 0.0, 10.0, "")?,
        None => friction,
    };
    let kind = t.kind.as_deref().unwrap_or("flat");
    let missing = |table: &str| c.error("terrain", format!("kind = \"{kind}\" needs a [terrain.{table}] table"));
    let shape = match kind {
        "flat" => TerrainShape::Flat,
        "slope" => {
            let s = t.slope.as_ref().ok_or_else(|| missing("slope"))?;
            TerrainShape::Slope {
                angle: c.range("terrain.slope.angle_deg", s.angle_deg, -45.0, 45.0, "deg")?.to_radians(),
                heading: c.range("terrain.slope.heading_deg", s.heading_deg, -360.0, 360.0, "deg")?.to_radians(),
            }
        }
        "steps" => {
            let s = t.steps.as_ref().ok_or_else(|| missing("steps"))?;
            let height = c.range("terrain.steps.height_mm", s.height_mm, -500.0, 500.0, "mm")? * 1e-3;
            if height == 0.0 {
                return Err(c.error("terrain.steps.height_mm", "is 0: steps rise (> 0) or fall (< 0)".into()));
            }
            if !(1..=100).contains(&s.count) {
                return Err(
                    c.error("terrain.steps.count", format!("value {} is outside the allowed range [1, 100]", s.count))
                );
            }
            TerrainShape::Steps {
                height,
                depth: c.range("terrain.steps.depth_mm", s.depth_mm, 10.0, 100_000.0, "mm")? * 1e-3,
                distance: c.range("terrain.steps.distance_mm", s.distance_mm, 0.0, 100_000.0, "mm")? * 1e-3,
                count: s.count,
            }
        }
        "rough" => {
            let r = t.rough.as_ref().ok_or_else(|| missing("rough"))?;
            let amplitude = c.range("terrain.rough.amplitude_mm", r.amplitude_mm, 0.0, 500.0, "mm")? * 1e-3;
            let correlation = c.range("terrain.rough.correlation_mm", r.correlation_mm, 10.0, 10_000.0, "mm")? * 1e-3;
            let cell = c.range("terrain.rough.cell_mm", r.cell_mm, 2.0, 1000.0, "mm")? * 1e-3;
            let x = c.interval("terrain.rough.x_range_m", r.x_range_m, -1000.0, 1000.0)?;
            let y = c.interval("terrain.rough.y_range_m", r.y_range_m, -1000.0, 1000.0)?;
            let cells = ((x[1] - x[0]) / cell + 1.0) * ((y[1] - y[0]) / cell + 1.0);
            if cells > 4e7 {
                return Err(c.error("terrain.rough.cell_mm", format!("{cells:.0} grid points over the ranges: at most 40 million (raise cell_mm or narrow the ranges)")));
            }
            TerrainShape::Grid(HeightGrid::rough(x, y, cell, amplitude, correlation, r.seed))
        }
        "heightmap" => {
            let h = t.heightmap.as_ref().ok_or_else(|| missing("heightmap"))?;
            let cell = c.range("terrain.heightmap.cell_mm", h.cell_mm, 1.0, 100_000.0, "mm")? * 1e-3;
            let scale = c.range("terrain.heightmap.height_scale_mm", h.height_scale_mm, 0.0, 1e6, "mm")? * 1e-3;
            c.vector("terrain.heightmap.origin_m", [h.origin_m[0], h.origin_m[1], 0.0], 1e4, "m")?;
            let path = file.parent().unwrap_or(Path::new(".")).join(&h.file);
            TerrainShape::Grid(
                read_height_map(&path, cell, scale, h.origin_m).map_err(|p| c.error("terrain.heightmap.file", p))?,
            )
        }
        other => {
            return Err(c.error("terrain.kind", format!("'{other}' is not one of flat, slope, steps, rough, heightmap")))
        }
    };
    let mut patches = Vec::new();
    for (k, p) in t.patch.iter().enumerate() {
        let field = format!("terrain.patch[{k}]");
        patches.push(FrictionPatch {
            x: c.interval(&format!("{field}.x_m"), p.x_m, -1e4, 1e4)?,
            y: c.interval(&format!("{field}.y_m"), p.y_m, -1e4, 1e4)?,
            friction: c.range(&format!("{field}.friction"), p.friction, 0.0, 10.0, "")?,
        });
    }
    let mut pushes = Vec::new();
    for (k, p) in raw.push.iter().enumerate() {
        let field = format!("push[{k}]");
        let at = c.range(&format!("{field}.at_s"), p.at_s, 0.0, duration, "s (within gait.duration_s)")?;
        let amount = match (p.dv_mps, p.impulse_ns) {
            (Some(dv), None) => PushAmount::Velocity(c.vector(&format!("{field}.dv_mps"), dv, 100.0, "m/s")?),
            (None, Some(j)) => PushAmount::Impulse(c.vector(&format!("{field}.impulse_ns"), j, 1e5, "N·s")?),
            _ => {
                return Err(
                    c.error(&field, "give one of dv_mps = [x, y, z] (m/s) or impulse_ns = [x, y, z] (N·s)".into())
                )
            }
        };
        let frame = match p.frame.as_deref().unwrap_or("heading") {
            "heading" => PushFrame::Heading,
            "world" => PushFrame::World,
            other => return Err(c.error(&format!("{field}.frame"), format!("'{other}' is not one of heading, world"))),
        };
        pushes.push(Push { at, amount, frame });
    }
    let random_pushes = match raw.pushes {
        None => None,
        Some(r) => {
            let interval = c.range("pushes.push_interval_s", r.push_interval_s, 0.01, 3600.0, "s")?;
            let start = match r.start_s {
                Some(s) => c.range("pushes.start_s", s, 0.0, duration, "s (within gait.duration_s)")?,
                None => startup + interval,
            };
            Some(RandomPushes {
                start,
                interval,
                max_dv: c.range("pushes.max_dv_mps", r.max_dv_mps, 0.0, 100.0, "m/s")?,
                seed: r.seed,
            })
        }
    };
    let payload = match raw.payload {
        None => Payload::default(),
        Some(p) => Payload {
            mass: c.range("payload.mass_kg", p.mass_kg, 0.0, 10_000.0, "kg")?,
            offset: c.vector("payload.offset_mm", p.offset_mm, 10_000.0, "mm")?.map(|x| x * 1e-3),
        },
    };
    Ok(WorldConfig { terrain: Terrain { shape, friction, patches }, pushes, random_pushes, payload })
}

/// A height map: a 16-bit grayscale PNG (`.png`) or a CSV of numbers. Its first row is the
/// map's top (the largest y), its columns run along +x, as a map seen from above; `origin` is
/// the {W} x, y of the bottom-left value. The problem, if any, names the file.
pub fn read_height_map(path: &Path, cell: f64, scale: f64, origin: [f64; 2]) -> Result<HeightGrid, String> {
    let shown = path.display();
    let (columns, rows_top_first): (usize, Vec<Vec<f64>>) = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        let bytes = std::fs::read(path).map_err(|e| format!("cannot read height map '{shown}': {e}"))?;
        let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        decoder.set_transformations(png::Transformations::IDENTITY);
        let mut reader = decoder.read_info().map_err(|e| format!("height map '{shown}': not a PNG: {e}"))?;
        let size = reader.output_buffer_size().ok_or_else(|| format!("height map '{shown}': too large"))?;
        let mut buf = vec![0; size];
        let info = reader.next_frame(&mut buf).map_err(|e| format!("height map '{shown}': {e}"))?;
        if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
            return Err(format!(
                "height map '{shown}': is {:?} at {:?} bits; it must be 16-bit grayscale",
                info.color_type, info.bit_depth
            ));
        }
        let (w, h) = (info.width as usize, info.height as usize);
        let rows = (0..h)
            .map(|i| {
                let line = &buf[i * info.line_size..i * info.line_size + 2 * w];
                line.chunks(2).map(|b| u16::from_be_bytes([b[0], b[1]]) as f64 * scale).collect()
            })
            .collect();
        (w, rows)
    } else {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read height map '{shown}': {e}"))?;
        let mut rows = Vec::new();
        for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let row: Result<Vec<f64>, String> = line
                .split(',')
                .enumerate()
                .map(|(k, v)| {
                    v.trim().parse::<f64>().map_err(|_| {
                        format!("height map '{shown}': line {}, value {}: '{}' is not a number", n + 1, k + 1, v.trim())
                    })
                })
                .collect();
            rows.push(row?.into_iter().map(|v| v * scale).collect::<Vec<f64>>());
        }
        let columns = rows.first().map_or(0, |r: &Vec<f64>| r.len());
        if let Some((n, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != columns) {
            return Err(format!(
                "height map '{shown}': row {} has {} values, the first has {columns}: every row needs the same count",
                n + 1,
                r.len()
            ));
        }
        (columns, rows)
    };
    let rows = rows_top_first.len();
    if columns < 2 || rows < 2 {
        return Err(format!("height map '{shown}': is {columns} × {rows}; it needs at least 2 × 2 values"));
    }
    let mut heights = Vec::with_capacity(rows * columns);
    for (n, row) in rows_top_first.iter().enumerate().rev() {
        for (k, &h) in row.iter().enumerate() {
            if !h.is_finite() || h < 0.0 {
                return Err(format!(
                    "height map '{shown}': row {}, column {}: height {h} m; heights must be finite and ≥ 0 (the plane z = 0 lies under the map)",
                    n + 1,
                    k + 1
                ));
            }
            heights.push(h);
        }
    }
    Ok(HeightGrid { kind: "heightmap", x0: origin[0], y0: origin[1], cell, columns, rows, heights })
}

#[cfg(test)]
mod tests {
    use crate::config::Config;
    use std::path::Path;

    fn parse_with(extra: &str) -> Result<Config, crate::config::ConfigError> {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.toml");
        let text = std::fs::read_to_string(&shipped).unwrap();
        Config::parse(&format!("{text}\n{extra}"), Path::new("/tmp/world-test.toml"))
    }

    #[test]
    fn the_paper_world_is_the_default_and_each_section_is_read_in_si() {
        let c = parse_with("").unwrap();
        assert_eq!(c.world, crate::world::WorldConfig::paper(0.9));
        let c = parse_with("[terrain]\nkind = \"steps\"\nfriction = 0.6\n[terrain.steps]\nheight_mm = -20\ndepth_mm = 250\ndistance_mm = 300\ncount = 2\n[[terrain.patch]]\nx_m = [0.5, 1.0]\ny_m = [-1, 1]\nfriction = 0.1\n[[push]]\nat_s = 3\nimpulse_ns = [0, 2, 0]\n[pushes]\npush_interval_s = 15\nmax_dv_mps = 1\nseed = 4\n[payload]\nmass_kg = 1.5\noffset_mm = [10, 0, 20]\n").unwrap();
        let w = &c.world;
        assert_eq!(
            w.terrain.shape,
            crate::world::terrain::TerrainShape::Steps { height: -0.02, depth: 0.25, distance: 0.3, count: 2 }
        );
        assert_eq!((w.terrain.friction, w.terrain.patches.len(), w.terrain.friction_at(0.7, 0.0)), (0.6, 1, 0.1));
        assert_eq!(w.pushes.len(), 1);
        assert_eq!(w.random_pushes.unwrap().start, 0.5 + 15.0);
        assert_eq!(w.payload.offset, [0.01, 0.0, 0.02]);
    }

    #[test]
    fn bad_world_input_names_the_file_the_field_and_the_allowed_range() {
        let cases = [
            ("[terrain]\nkind = \"slope\"\n[terrain.slope]\nangle_deg = 90\n", "terrain.slope.angle_deg", "[-45, 45] deg"),
            ("[terrain]\nkind = \"slope\"\n", "terrain", "needs a [terrain.slope] table"),
            ("[terrain]\nkind = \"lava\"\n", "terrain.kind", "not one of flat, slope, steps, rough, heightmap"),
            ("[[push]]\nat_s = 11\ndv_mps = [0, 1, 0]\n", "push[0].at_s", "[0, 10] s (within gait.duration_s)"),
            ("[[push]]\nat_s = 1\n", "push[0]", "give one of dv_mps"),
            ("[[push]]\nat_s = 1\ndv_mps = [0, 1, 0]\nframe = \"body\"\n", "push[0].frame", "not one of heading, world"),
            ("[payload]\nmass_kg = -1\n", "payload.mass_kg", "[0, 10000] kg"),
            ("[terrain]\nkind = \"rough\"\n[terrain.rough]\namplitude_mm = nan\ncorrelation_mm = 100\nseed = 1\n", "terrain.rough.amplitude_mm", "NaN"),
            ("[[terrain.patch]]\nx_m = [1, 0]\ny_m = [0, 1]\nfriction = 0.1\n", "terrain.patch[0].x_m", "is empty"),
            ("[terrain]\nkind = \"heightmap\"\n[terrain.heightmap]\nfile = \"no-such-map.png\"\ncell_mm = 10\nheight_scale_mm = 1\n", "terrain.heightmap.file", "cannot read height map '/tmp/no-such-map.png'"),
        ];
        for (extra, field, says) in cases {
            let e = parse_with(extra).unwrap_err();
            assert_eq!(e.field, field, "{extra}: {e}");
            assert!(e.to_string().contains(says) && e.to_string().contains("/tmp/world-test.toml"), "{extra}: {e}");
        }
        let e = parse_with("[physics]\nsolver_iterations = 2\nfriction = 0.9\n").unwrap_err();
        assert!(e.to_string().contains("duplicate"), "{e}");
    }

    #[test]
    fn a_height_map_of_the_wrong_shape_or_with_bad_heights_is_named() {
        let dir = std::env::temp_dir().join(format!("quadvtc-maps-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases = [
            ("ragged.csv", "0,0,0\n0,0\n", "row 2 has 2 values, the first has 3"),
            ("one.csv", "0,0,0\n", "is 3 × 1; it needs at least 2 × 2"),
            ("nan.csv", "0,0\n0,NaN\n", "row 2, column 2: height NaN m"),
            ("negative.csv", "0,-1\n0,0\n", "row 1, column 2: height -0.001 m"),
            ("word.csv", "0,a\n0,0\n", "line 1, value 2: 'a' is not a number"),
            ("text.png", "not a png", "not a PNG"),
        ];
        for (name, text, says) in cases {
            let path = dir.join(name);
            std::fs::write(&path, text).unwrap();
            let e = super::read_height_map(&path, 0.01, 0.001, [0.0, 0.0]).unwrap_err();
            assert!(e.contains(says) && e.contains(name), "{name}: {e}");
        }
        // The first row is the map's top: the largest y.
        let path = dir.join("ok.csv");
        std::fs::write(&path, "5,6\n1,2\n").unwrap();
        let grid = super::read_height_map(&path, 0.01, 0.001, [0.0, 0.0]).unwrap();
        assert_eq!(grid.heights, vec![0.001, 0.002, 0.005, 0.006]);
        assert_eq!(grid.height(0.0, 0.01), 0.005);
        std::fs::remove_dir_all(&dir).ok();
    }
}
