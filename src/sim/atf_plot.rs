//! `simulate atf-curves --out DIR`'s curves.png: apparent against simulated
//! focal distance, one panel per pupil (rows) and frequency (columns), one
//! line per rule, the identity dashed grey, the eye's focus on a real object
//! dashed black where it is not the identity, and the planes as grey
//! verticals. The
//! y axis of every panel is scaled to the curves it holds.

use super::atf_curves::AtfCurve;
use crate::plot::font_available;
use crate::render::output::png_rgb8;
use anyhow::{anyhow, Result};
use plotters::prelude::*;

/// One rule's colour, the same in every panel.
fn colour(i: usize) -> RGBColor {
    const PALETTE: [RGBColor; 6] = [
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    PALETTE[i % PALETTE.len()]
}

/// `curves` as (pupil mm, curve); `title` names the eye.
pub fn atf_curves_png(
    curves: &[(f64, AtfCurve)],
    planes_d: &[f64],
    title: &str,
) -> Result<Vec<u8>> {
    let text = font_available();
    let mut pupils: Vec<f64> = Vec::new();
    let mut cpds: Vec<f64> = Vec::new();
    let mut rules: Vec<String> = Vec::new();
    for (p, c) in curves {
        if !pupils.contains(p) {
            pupils.push(*p);
        }
        if !cpds.contains(&c.cpd) {
            cpds.push(c.cpd);
        }
        if !rules.contains(&c.filter) {
            rules.push(c.filter.clone());
        }
    }
    anyhow::ensure!(!curves.is_empty(), "no curves to plot");
    let (w, h) = (300 * cpds.len() as u32 + 20, 300 * pupils.len() as u32 + 60);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    let r: Result<(), Box<dyn std::error::Error>> = (|| {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(40);
        if text {
            top.draw(&Text::new(
                title.to_string(),
                (12, 10),
                ("sans-serif", 18).into_font(),
            ))?;
        }
        let panels = body.split_evenly((pupils.len(), cpds.len()));
        for (k, area) in panels.iter().enumerate() {
            let (pupil, cpd) = (pupils[k / cpds.len()], cpds[k % cpds.len()]);
            let here: Vec<(usize, &AtfCurve)> = curves
                .iter()
                .filter(|(p, c)| *p == pupil && c.cpd == cpd)
                .map(|(_, c)| (rules.iter().position(|r| *r == c.filter).unwrap_or(0), c))
                .collect();
            let xs = here.iter().flat_map(|(_, c)| c.truth_d.iter().copied());
            let (x0, x1) = crate::plot::data_range(xs, 0.05);
            let ys = here
                .iter()
                .flat_map(|(_, c)| c.apparent_d.iter().chain(&c.real_d).copied())
                .chain([x0, x1]);
            let (y0, y1) = crate::plot::data_range(ys, 0.05);
            let mut b = ChartBuilder::on(area);
            b.margin(8);
            if text {
                b.caption(format!("{cpd} cpd, {pupil} mm"), ("sans-serif", 14))
                    .x_label_area_size(30)
                    .y_label_area_size(40);
            }
            let mut chart = b.build_cartesian_2d(x0..x1, y0..y1)?;
            let mut mesh = chart.configure_mesh();
            mesh.light_line_style(RGBColor(238, 238, 238));
            if text {
                mesh.x_desc("simulated (D)").y_desc("apparent (D)");
            } else {
                mesh.x_labels(0).y_labels(0);
            }
            mesh.draw()?;
            chart.draw_series(DashedLineSeries::new(
                [(x0, x0), (x1, x1)],
                6,
                4,
                RGBColor(150, 150, 150).stroke_width(1),
            ))?;
            if let Some((_, c)) = here.first() {
                if c.real_d.len() == c.truth_d.len() && c.real_d != c.truth_d {
                    chart.draw_series(DashedLineSeries::new(
                        c.truth_d.iter().copied().zip(c.real_d.iter().copied()),
                        6,
                        4,
                        BLACK.stroke_width(1),
                    ))?;
                }
            }
            for &p in planes_d {
                chart.draw_series(LineSeries::new([(p, y0), (p, y1)], RGBColor(215, 215, 215)))?;
            }
            for (i, c) in &here {
                let s = chart.draw_series(LineSeries::new(
                    c.truth_d.iter().copied().zip(c.apparent_d.iter().copied()),
                    colour(*i).stroke_width(2),
                ))?;
                if text && k == 0 {
                    let col = colour(*i);
                    s.label(c.filter.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2))
                    });
                }
            }
            if text && k == 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperLeft)
                    .background_style(WHITE.mix(0.9))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 12))
                    .draw()?;
            }
        }
        root.present()?;
        Ok(())
    })();
    r.map_err(|e| anyhow!("plotting the curves: {e}"))?;
    png_rgb8(w, h, &rgb)
}
