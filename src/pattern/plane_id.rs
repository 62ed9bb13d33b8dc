//! `plane-id`: each tile at its own grey, labelled with its eye and plane
//! ("L NEAR") in a 5 × 7 pixel font, drawn upright in the layer so that it
//! reads the right way round at the eye whatever the tile's mirrors do.

use super::view::ViewGeometry;
use crate::calibration::Calibration;

/// Rows of a 5 × 7 glyph, most significant of 5 bits leftmost.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        'A' => [14, 17, 17, 31, 17, 17, 17],
        'B' => [30, 17, 17, 30, 17, 17, 30],
        'C' => [14, 17, 16, 16, 16, 17, 14],
        'D' => [30, 17, 17, 17, 17, 17, 30],
        'E' => [31, 16, 16, 30, 16, 16, 31],
        'F' => [31, 16, 16, 30, 16, 16, 16],
        'G' => [14, 17, 16, 23, 17, 17, 15],
        'H' => [17, 17, 17, 31, 17, 17, 17],
        'I' => [14, 4, 4, 4, 4, 4, 14],
        'J' => [7, 2, 2, 2, 2, 18, 12],
        'K' => [17, 18, 20, 24, 20, 18, 17],
        'L' => [16, 16, 16, 16, 16, 16, 31],
        'M' => [17, 27, 21, 21, 17, 17, 17],
        'N' => [17, 17, 25, 21, 19, 17, 17],
        'O' => [14, 17, 17, 17, 17, 17, 14],
        'P' => [30, 17, 17, 30, 16, 16, 16],
        'Q' => [14, 17, 17, 17, 21, 18, 13],
        'R' => [30, 17, 17, 30, 20, 18, 17],
        'S' => [15, 16, 16, 14, 1, 1, 30],
        'T' => [31, 4, 4, 4, 4, 4, 4],
        'U' => [17, 17, 17, 17, 17, 17, 14],
        'V' => [17, 17, 17, 17, 17, 10, 4],
        'W' => [17, 17, 17, 21, 21, 21, 10],
        'X' => [17, 17, 10, 4, 10, 17, 17],
        'Y' => [17, 17, 10, 4, 4, 4, 4],
        'Z' => [31, 1, 2, 4, 8, 16, 31],
        '0' => [14, 17, 19, 21, 25, 17, 14],
        '1' => [4, 12, 4, 4, 4, 4, 14],
        '2' => [14, 17, 1, 2, 4, 8, 31],
        '3' => [31, 2, 4, 2, 1, 17, 14],
        '4' => [2, 6, 10, 18, 31, 2, 2],
        '5' => [31, 16, 30, 1, 1, 17, 14],
        '6' => [6, 8, 16, 30, 17, 17, 14],
        '7' => [31, 1, 2, 4, 8, 8, 8],
        '8' => [14, 17, 17, 14, 17, 17, 14],
        '9' => [14, 17, 17, 15, 1, 2, 12],
        '-' => [0, 0, 0, 31, 0, 0, 0],
        '_' => [0, 0, 0, 0, 0, 0, 31],
        '.' => [0, 0, 0, 0, 0, 12, 12],
        ' ' => [0; 7],
        _ => [31, 17, 17, 17, 17, 17, 31],
    }
}

/// The background radiance of view `view` of `views`: distinct greys,
/// (view + 1) / (views + 1) of half white, so the label stays brighter.
pub fn background(view: usize, views: usize) -> f32 {
    0.5 * (view + 1) as f32 / (views + 1) as f32
}

/// The label of each view, eye-major.
pub struct Labels {
    text: Vec<String>,
    planes: usize,
}

impl Labels {
    pub fn new(cal: &Calibration) -> Self {
        let n = cal.planes.len();
        let text = (0..2 * n)
            .map(|v| {
                let eye = if v / n == 0 { "L" } else { "R" };
                format!("{eye} {}", cal.planes[v % n].name)
            })
            .collect();
        Labels { text, planes: n }
    }

    pub fn text(&self, eye: usize, plane: usize) -> &str {
        &self.text[eye * self.planes + plane]
    }

    /// The glyph cell size (layer pixels) for a layer of height `h`: the
    /// label's 7 rows fill an eighth of it.
    pub fn cell(h: u32) -> u32 {
        (h / 56).max(1)
    }

    /// Whether layer pixel (x, y) is ink of the label, which starts one
    /// glyph cell in from the top-left corner.
    pub fn ink(&self, geo: &ViewGeometry, x: u32, y: u32) -> bool {
        let s = Self::cell(geo.layer_size[1]);
        let (gx, gy) = (x / s, y / s);
        if !(1..8).contains(&gy) || gx < 1 {
            return false;
        }
        let col = gx - 1;
        let (index, within) = ((col / 6) as usize, col % 6);
        let Some(c) = self.text(geo.eye, geo.plane).chars().nth(index) else {
            return false;
        };
        within < 5 && glyph(c)[(gy - 1) as usize] & (16 >> within) != 0
    }

    pub fn radiance(&self, geo: &ViewGeometry, x: u32, y: u32) -> [f32; 3] {
        if self.ink(geo, x, y) {
            [1.0; 3]
        } else {
            [background(geo.eye * self.planes + geo.plane, 2 * self.planes); 3]
        }
    }
}
