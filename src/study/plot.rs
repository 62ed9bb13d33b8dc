//! `pareto.png` (worst PSNR against cost, one panel per scene, each
//! configuration a labelled point, the front drawn) and `atf.png` (apparent
//! against true focal distance per linear filter at 2, 4 and 8 cpd, analytic
//! curves, with the gratings' measured points of every filter). Axes are
//! scaled to the data. Text needs the font of `crate::plot`; without it
//! the plots are drawn without text.

use super::report::{cost_ms, pareto};
use super::{Row, StudyReport, ATF_CPDS};
use crate::plot::font_available;
use crate::render::output::png_rgb8;
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type DynErr = Box<dyn std::error::Error>;

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn colour_of(filter: &str) -> RGBColor {
    match filter {
        "box" => PALETTE[0],
        "tent" => PALETTE[1],
        f if f.starts_with("smoothstep") => RGBColor(140, 86, 75),
        f => match f
            .strip_prefix("optimal:")
            .and_then(|n| n.parse::<usize>().ok())
        {
            Some(n) => PALETTE[2 + (n.max(1).ilog2() as usize / 2) % 6],
            None => BLACK,
        },
    }
}

fn to_png(size: (u32, u32), draw: impl FnOnce(Area) -> Result<(), DynErr>) -> Result<Vec<u8>> {
    let mut rgb = vec![255u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        draw(root.clone()).map_err(|e| anyhow!("drawing: {e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    png_rgb8(size.0, size.1, &rgb)
}

fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = (hi - lo).abs().max(1e-6);
    (lo - frac * span, hi + frac * span)
}

/// `pareto.png`.
pub fn pareto_png(r: &StudyReport) -> Result<Vec<u8>> {
    pareto_png_with(r, font_available())
}

pub fn pareto_png_with(r: &StudyReport, text: bool) -> Result<Vec<u8>> {
    let cols = r.scenes.len().clamp(1, 3);
    let rows_n = r.scenes.len().div_ceil(cols).max(1);
    let size = (560 * cols as u32, 460 * rows_n as u32);
    to_png(size, |root| {
        let panels = root.split_evenly((rows_n, cols));
        for (scene, area) in r.scenes.iter().zip(panels) {
            let rows: Vec<&Row> = r.rows.iter().filter(|x| &x.scene == scene).collect();
            panel(&area, scene, &rows, text)?;
        }
        Ok(())
    })
}

fn panel(area: &Area, scene: &str, rows: &[&Row], text: bool) -> Result<(), DynErr> {
    let finite = |v: f64| v.is_finite();
    let costs: Vec<f64> = rows
        .iter()
        .map(|x| cost_ms(x))
        .filter(|v| finite(*v) && *v > 0.0)
        .collect();
    let psnrs: Vec<f64> = rows
        .iter()
        .map(|x| x.psnr_worst_db)
        .filter(|v| finite(*v))
        .collect();
    if costs.is_empty() || psnrs.is_empty() {
        return Ok(());
    }
    let (c0, c1) = (
        costs.iter().cloned().fold(f64::INFINITY, f64::min),
        costs.iter().cloned().fold(0.0, f64::max),
    );
    // Log axis: the decomposition's seconds and the GPU's milliseconds on one plot.
    let (x0, x1) = (c0 / 1.4, c1 * 1.4);
    let (y0, y1) = padded(
        psnrs.iter().cloned().fold(f64::INFINITY, f64::min),
        psnrs.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        0.12,
    );
    let mut b = ChartBuilder::on(area);
    b.margin(12);
    if text {
        b.caption(scene, ("sans-serif", 17))
            .x_label_area_size(40)
            .y_label_area_size(55);
    } else {
        b.x_label_area_size(8).y_label_area_size(8);
    }
    // Enough decimals that neighbouring ticks differ (a 0.01 dB range shows).
    let digits = (-((y1 - y0) / 6.0).log10()).ceil().clamp(1.0, 4.0) as usize;
    let y_fmt = move |v: &f64| format!("{v:.digits$}");
    let x_fmt = |v: &f64| format!("{v:.0}");
    // A log axis only where the costs span a decade (the decomposition's
    // seconds next to the GPU's milliseconds).
    let log = x1 / x0 > 10.0;
    macro_rules! mesh {
        ($chart:expr, $desc:expr) => {{
            let mut mesh = $chart.configure_mesh();
            mesh.light_line_style(RGBColor(235, 235, 235));
            if text {
                mesh.x_desc($desc)
                    .y_desc("worst PSNR (dB)")
                    .x_label_formatter(&x_fmt)
                    .y_label_formatter(&y_fmt)
                    .label_style(("sans-serif", 13))
                    .axis_desc_style(("sans-serif", 14));
            } else {
                mesh.x_labels(0).y_labels(0);
            }
            mesh.draw()?;
        }};
    }
    if log {
        let mut chart = b.build_cartesian_2d((x0..x1).log_scale(), y0..y1)?;
        mesh!(chart, "cost per frame: GPU + CPU ms (log scale)");
        points(&mut chart, rows, text)
    } else {
        let (x0, x1) = padded(c0, c1, 0.15);
        let mut chart = b.build_cartesian_2d(x0.max(0.0)..x1, y0..y1)?;
        mesh!(chart, "cost per frame: GPU + CPU ms");
        points(&mut chart, rows, text)
    }
}

fn points<X>(
    chart: &mut ChartContext<
        '_,
        BitMapBackend<'_>,
        Cartesian2d<X, plotters::coord::types::RangedCoordf64>,
    >,
    rows: &[&Row],
    text: bool,
) -> Result<(), DynErr>
where
    X: Ranged<ValueType = f64>,
{
    let finite = |v: f64| v.is_finite();
    let front = pareto(rows);
    let mut line: Vec<(f64, f64)> = front
        .iter()
        .map(|&i| (cost_ms(rows[i]), rows[i].psnr_worst_db))
        .collect();
    line.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart.draw_series(LineSeries::new(line, BLACK.stroke_width(2)))?;
    for (i, x) in rows.iter().enumerate() {
        let p = (cost_ms(x), x.psnr_worst_db);
        if !(finite(p.0) && p.0 > 0.0 && finite(p.1)) {
            continue;
        }
        let c = colour_of(&x.filter);
        let on = front.contains(&i);
        chart.draw_series(std::iter::once(Circle::new(
            p,
            if on { 6 } else { 4 },
            if on { c.filled() } else { c.stroke_width(2) },
        )))?;
        if text {
            // Labels alternate above and below their points, so that
            // neighbours of similar cost stay readable.
            let dy = if i % 2 == 0 { -16 } else { 6 };
            chart.draw_series(std::iter::once(
                EmptyElement::at(p)
                    + Text::new(
                        x.config.clone(),
                        (8, dy),
                        ("sans-serif", 11).into_font().color(&c),
                    ),
            ))?;
        }
    }
    Ok(())
}

/// Where `c`'s eye focuses a real object at `d` (D): its `real_d`
/// interpolated linearly over `truth_d`, `d` itself where none was kept or
/// `d` is outside.
fn real_object_at(c: &crate::sim::atf_curves::AtfCurve, d: f64) -> f64 {
    let n = c.truth_d.len().min(c.real_d.len());
    (1..n)
        .find(|&i| (c.truth_d[i - 1]..=c.truth_d[i]).contains(&d))
        .map_or(d, |i| {
            let (t0, t1) = (c.truth_d[i - 1], c.truth_d[i]);
            let u = if t1 > t0 { (d - t0) / (t1 - t0) } else { 0.0 };
            c.real_d[i - 1] + u * (c.real_d[i] - c.real_d[i - 1])
        })
}

/// `atf.png`: analytic curves for the study's rules on the planes of `cal`, the
/// gratings' measured points from the rows on those planes.
pub fn atf_png(r: &StudyReport) -> Result<Vec<u8>> {
    atf_png_with(r, font_available())
}

pub fn atf_png_with(r: &StudyReport, text: bool) -> Result<Vec<u8>> {
    let planes: Vec<f64> = r.calibration_planes_d.clone();
    // The run's own curves, for its eye (`crate::sim::atf_curves::curves`).
    let curves = &r.atf_curves;
    let lo = planes.iter().cloned().fold(f64::INFINITY, f64::min) - 0.4;
    let hi = planes.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 0.4;
    let same_planes = |x: &Row| {
        x.planes_d.len() == planes.len()
            && x.planes_d
                .iter()
                .zip(&planes)
                .all(|(a, b)| (a - b).abs() < 1e-9)
            && x.output == "dither8"
    };
    let points: Vec<(f64, f64, f64, String)> = r
        .rows
        .iter()
        .filter(|x| same_planes(x))
        .filter_map(|x| {
            let g = super::atf::GratingTarget::of_spec(&x.scene).ok()??;
            let e = x.grating_error_d?;
            // The error is against where the eye focuses a real grating
            // there: drawn from that point, as the curves are judged.
            let real = curves
                .iter()
                .find(|c| c.cpd == g.cpd)
                .map_or(g.diopters, |c| real_object_at(c, g.diopters));
            Some((g.cpd, g.diopters, real + e, x.filter.clone()))
        })
        .collect();
    let size = (1500, 520);
    to_png(size, |root| {
        let panels = root.split_evenly((1, ATF_CPDS.len()));
        for (k, (cpd, area)) in ATF_CPDS.iter().zip(panels).enumerate() {
            let mut ys: Vec<f64> = curves
                .iter()
                .filter(|c| c.cpd == *cpd)
                .flat_map(|c| c.apparent_d.iter().chain(&c.real_d).copied())
                .collect();
            ys.extend(points.iter().filter(|p| p.0 == *cpd).map(|p| p.2));
            ys.extend([lo, hi]);
            let (y0, y1) = padded(
                ys.iter().cloned().fold(f64::INFINITY, f64::min),
                ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
                0.05,
            );
            let mut b = ChartBuilder::on(&area);
            b.margin(12);
            if text {
                b.caption(
                    format!("{cpd} cpd, {} mm pupil", r.pupil_mm),
                    ("sans-serif", 17),
                )
                .x_label_area_size(40)
                .y_label_area_size(50);
            } else {
                b.x_label_area_size(8).y_label_area_size(8);
            }
            let mut chart = b.build_cartesian_2d(lo..hi, y0..y1)?;
            {
                let mut mesh = chart.configure_mesh();
                mesh.light_line_style(RGBColor(235, 235, 235));
                if text {
                    mesh.x_desc("true distance (D)")
                        .y_desc("apparent focal distance (D)")
                        .label_style(("sans-serif", 13))
                        .axis_desc_style(("sans-serif", 14));
                } else {
                    mesh.x_labels(0).y_labels(0);
                }
                mesh.draw()?;
            }
            chart.draw_series(DashedLineSeries::new(
                [(lo, lo), (hi, hi)],
                6,
                4,
                RGBColor(150, 150, 150).stroke_width(1),
            ))?;
            // An eye with aberrations or LCA focuses a real object away from
            // its distance; the rules are judged against where it does
            // (`AtfCurve::real_d`), so that curve is drawn, in black.
            if let Some(c) = curves.iter().find(|c| c.cpd == *cpd).filter(|c| {
                c.real_d.len() == c.truth_d.len()
                    && c.real_d
                        .iter()
                        .zip(&c.truth_d)
                        .any(|(r, t)| (r - t).abs() > 1e-6)
            }) {
                let s = chart.draw_series(DashedLineSeries::new(
                    c.truth_d.iter().copied().zip(c.real_d.iter().copied()),
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))?;
                if text && k == 0 {
                    s.label("real object, this eye").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1))
                    });
                }
            }
            for &p in &planes {
                chart.draw_series(LineSeries::new(
                    [(p, y0), (p, y1)],
                    RGBColor(220, 220, 220).stroke_width(1),
                ))?;
            }
            for c in curves.iter().filter(|c| c.cpd == *cpd) {
                let colour = colour_of(&c.filter);
                let s = chart.draw_series(LineSeries::new(
                    c.truth_d.iter().copied().zip(c.apparent_d.iter().copied()),
                    colour.stroke_width(2),
                ))?;
                if text && k == 0 {
                    s.label(format!("{} (analytic)", c.filter))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                        });
                }
            }
            let mut labelled: Vec<String> = Vec::new();
            for (_, t, a, f) in points.iter().filter(|p| p.0 == *cpd) {
                let colour = colour_of(f);
                let s = chart.draw_series(std::iter::once(Cross::new(
                    (*t, *a),
                    7,
                    colour.stroke_width(2),
                )))?;
                if text && k == 0 && !labelled.contains(f) {
                    labelled.push(f.clone());
                    s.label(format!("{f} (measured, grating)"))
                        .legend(move |(x, y)| Cross::new((x + 9, y), 5, colour.stroke_width(2)));
                }
            }
            if text && k == 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperLeft)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 12))
                    .draw()?;
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::real_object_at;
    use crate::sim::atf_curves::AtfCurve;

    /// A grating's point is drawn from where the eye focuses a real object:
    /// linear between kept points, the distance itself without them.
    #[test]
    fn the_real_object_is_interpolated_between_kept_points() {
        let mut c = AtfCurve {
            cpd: 8.0,
            filter: "tent".into(),
            truth_d: vec![1.0, 2.0, 3.0],
            apparent_d: vec![1.0, 2.0, 3.0],
            real_d: vec![0.9, 1.8, 2.9],
        };
        assert!((real_object_at(&c, 2.25) - 2.075).abs() < 1e-12);
        assert!((real_object_at(&c, 1.0) - 0.9).abs() < 1e-12);
        assert_eq!(real_object_at(&c, 3.5), 3.5);
        c.real_d.clear();
        assert_eq!(real_object_at(&c, 2.25), 2.25);
    }
}
