//! Figures, drawn with plotters into PNG files. Text uses the DejaVu Sans font shipped in
//! `assets/fonts/` (registered once), so no system font library is needed.

use anyhow::{anyhow, Result};
use nalgebra::Vector3;
use plotters::prelude::*;
use quadvtc_shared::robot::LegId;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // The font is compiled in and known good; failure here would be a build defect.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_err() {
            panic!("the bundled DejaVu Sans font does not load: a build defect");
        }
    });
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let pad = ((hi - lo) * 0.05).max(1.0);
    (lo - pad, hi + pad)
}

const CLOUD: RGBColor = RGBColor(40, 110, 180);
const PATH: RGBColor = RGBColor(220, 40, 30);

/// The paper's Fig. 11: the Monte Carlo workspace of one leg in four views (3D projection, XY,
/// XZ, YZ) of its leg frame {0}, in mm, with the configured gait's foot path over it.
pub fn workspace_figure(
    path: &Path,
    points_m: &[Vector3<f64>],
    foot_path_m: &[Vector3<f64>],
    leg: LegId,
) -> Result<()> {
    register_font();
    let to_mm = |p: &Vector3<f64>| (p.x * 1e3, p.y * 1e3, p.z * 1e3);
    let pts: Vec<(f64, f64, f64)> = points_m.iter().map(to_mm).collect();
    let foot: Vec<(f64, f64, f64)> = foot_path_m.iter().map(to_mm).collect();
    let all = || pts.iter().chain(foot.iter());
    let xr = range_of(all().map(|p| p.0));
    let yr = range_of(all().map(|p| p.1));
    let zr = range_of(all().map(|p| p.2));

    let root = BitMapBackend::new(path, (1600, 1300)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("drawing {}: {e}", path.display()))?;
    let title = format!("Leg workspace, leg {leg} ({} Monte Carlo samples); red: planned foot path", pts.len());
    let root = root.titled(&title, ("sans-serif", 30)).map_err(|e| anyhow!("{e}"))?;
    let panels = root.split_evenly((2, 2));
    let err = |e: DrawingAreaErrorKind<_>| anyhow!("drawing {}: {e:?}", path.display());

    // (a) 3D projection.
    {
        let mut chart = ChartBuilder::on(&panels[0])
            .caption("(a) 3D view", ("sans-serif", 24))
            .margin(10)
            .build_cartesian_3d(xr.0..xr.1, zr.0..zr.1, yr.0..yr.1)
            .map_err(err)?;
        chart.with_projection(|mut p| {
            p.yaw = 0.6;
            p.pitch = 0.35;
            p.scale = 0.85;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .label_style(("sans-serif", 14))
            .x_formatter(&|v| format!("x0 {v:.0}"))
            .y_formatter(&|v| format!("z0 {v:.0}"))
            .z_formatter(&|v| format!("y0 {v:.0}"))
            .draw()
            .map_err(err)?;
        chart.draw_series(pts.iter().map(|&(x, y, z)| Pixel::new((x, z, y), CLOUD.mix(0.5)))).map_err(err)?;
        chart.draw_series(foot.iter().map(|&(x, y, z)| Circle::new((x, z, y), 2, PATH.filled()))).map_err(err)?;
    }

    // (b)–(d): planar views.
    type Projection = fn(&(f64, f64, f64)) -> (f64, f64);
    type View<'a> = (&'a str, &'a str, &'a str, Projection, (f64, f64), (f64, f64));
    let views: [View; 3] = [
        ("(b) XY plane", "x0 (mm)", "y0 (mm)", |p| (p.0, p.1), xr, yr),
        ("(c) XZ plane", "x0 (mm)", "z0 (mm)", |p| (p.0, p.2), xr, zr),
        ("(d) YZ plane", "y0 (mm)", "z0 (mm)", |p| (p.1, p.2), yr, zr),
    ];
    for (k, (caption, xl, yl, project, hr, vr)) in views.into_iter().enumerate() {
        let mut chart = ChartBuilder::on(&panels[k + 1])
            .caption(caption, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(hr.0..hr.1, vr.0..vr.1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(xl)
            .y_desc(yl)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(pts.iter().map(|p| Pixel::new(project(p), CLOUD.mix(0.5))))
            .map_err(err)?
            .label("reachable foot positions")
            .legend(|(x, y)| Circle::new((x, y), 4, CLOUD.filled()));
        chart
            .draw_series(foot.iter().map(|p| Circle::new(project(p), 2, PATH.filled())))
            .map_err(err)?
            .label("planned foot path")
            .legend(|(x, y)| Circle::new((x, y), 4, PATH.filled()));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}

/// One line of a chart.
pub struct Series<'a> {
    pub name: &'a str,
    pub color: RGBColor,
    pub dashed: bool,
    pub points: Vec<(f64, f64)>,
}

/// A labelled line chart of one or more series into `area`.
fn draw_lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing {title}: {e:?}");
    let xs = range_of_tight(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let ys = range_of_padded(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(err)?;
    for s in series {
        let style = ShapeStyle { color: s.color.to_rgba(), filled: false, stroke_width: 2 };
        let color = s.color;
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(s.points.iter().copied(), 6, 4, style))
                .map_err(err)?
                .label(s.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        } else {
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), style))
                .map_err(err)?
                .label(s.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    Ok(())
}

fn range_of_tight(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

fn range_of_padded(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = range_of_tight(values);
    let pad = (hi - lo) * 0.08;
    (lo - pad, hi + pad)
}

/// A figure of stacked panels (each a line chart), with an overall title.
pub fn line_figure(
    path: &Path,
    title: &str,
    panels: &[(&str, &str, &str, Vec<Series>)],
    size: (u32, u32),
) -> Result<()> {
    register_font();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("drawing {}: {e}", path.display()))?;
    let root = root.titled(title, ("sans-serif", 28)).map_err(|e| anyhow!("{e}"))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, (caption, x_label, y_label, series)) in areas.iter().zip(panels) {
        draw_lines(area, caption, x_label, y_label, series)?;
    }
    root.present().map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}
