//! A tile: the rectangle of the monitor that shows one (eye, plane) layer,
//! with the flips and quarter turns its mirrors introduce and its alignment warp.
//!
//! Layer pixel coordinates (u, v) run over [0, w_l] x [0, h_l], v down. The
//! mapping layer -> monitor is: flip (in the layer frame), rotate clockwise by
//! quarter turns, warp by the homography (tile-local), offset by the origin.

use super::homography::Homography;
use glam::DVec2;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct QuarterTurns(pub u8);

impl QuarterTurns {
    pub fn from_degrees(deg: i64) -> Option<Self> {
        if deg.rem_euclid(90) != 0 {
            return None;
        }
        Some(QuarterTurns((deg.rem_euclid(360) / 90) as u8))
    }

    pub fn degrees(self) -> u32 {
        self.0 as u32 * 90
    }

    /// Whether width and height swap between layer and tile.
    pub fn swaps_axes(self) -> bool {
        self.0 % 2 == 1
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Tile {
    pub eye: usize,
    pub plane: usize,
    /// Top-left monitor pixel.
    pub origin: [u32; 2],
    /// Size on the monitor (pixels).
    pub size: [u32; 2],
    pub flip_x: bool,
    pub flip_y: bool,
    pub rotation: QuarterTurns,
    pub warp: Homography,
    /// Layers rendered at 1/k of the tile's resolution on each axis (rounded
    /// up) and magnified by the present pass; 1 for one layer pixel per tile
    /// pixel. Not a calibration key: a render option (`dioptra study`'s
    /// resolution axis) that lives here so every map between layer and
    /// monitor sees it.
    pub layer_divisor: u32,
}

impl Tile {
    /// Size of the layer rendered for this tile: the tile's size with the
    /// rotation undone (so that layer pixels map one to one onto tile
    /// pixels), divided by [`Tile::layer_divisor`] rounded up.
    pub fn layer_size(&self) -> [u32; 2] {
        let k = self.layer_divisor.max(1);
        self.full_layer_size().map(|v| v.div_ceil(k))
    }

    /// The layer size at one layer pixel per tile pixel.
    pub fn full_layer_size(&self) -> [u32; 2] {
        if self.rotation.swaps_axes() {
            [self.size[1], self.size[0]]
        } else {
            self.size
        }
    }

    /// Full-size layer pixels per layer pixel, per layer axis (1 at full size).
    pub fn layer_magnification(&self) -> [f64; 2] {
        let (full, l) = (self.full_layer_size(), self.layer_size());
        [full[0] as f64 / l[0] as f64, full[1] as f64 / l[1] as f64]
    }

    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.origin[0]
            && y >= self.origin[1]
            && x - self.origin[0] < self.size[0]
            && y - self.origin[1] < self.size[1]
    }

    pub fn overlaps(&self, other: &Tile) -> bool {
        let (a0, a1) = (
            self.origin,
            [self.origin[0] + self.size[0], self.origin[1] + self.size[1]],
        );
        let (b0, b1) = (
            other.origin,
            [
                other.origin[0] + other.size[0],
                other.origin[1] + other.size[1],
            ],
        );
        a0[0] < b1[0] && b0[0] < a1[0] && a0[1] < b1[1] && b0[1] < a1[1]
    }

    /// Layer coordinates -> tile-local coordinates on an ideal display (no warp).
    pub fn layer_to_ideal(&self, p: DVec2) -> DVec2 {
        let m = self.layer_magnification();
        self.oriented_to_ideal(DVec2::new(p.x * m[0], p.y * m[1]), self.full_layer_size())
    }

    /// The flips and quarter turns of a layer of size `wh`: its coordinates
    /// -> tile-local ideal coordinates.
    pub fn oriented_to_ideal(&self, p: DVec2, wh: [u32; 2]) -> DVec2 {
        let [w, h] = wh.map(|v| v as f64);
        let u = if self.flip_x { w - p.x } else { p.x };
        let v = if self.flip_y { h - p.y } else { p.y };
        match self.rotation.0 {
            0 => DVec2::new(u, v),
            1 => DVec2::new(h - v, u),
            2 => DVec2::new(w - u, h - v),
            _ => DVec2::new(v, w - u),
        }
    }

    /// Inverse of [`Tile::layer_to_ideal`].
    pub fn ideal_to_layer(&self, q: DVec2) -> DVec2 {
        let p = self.ideal_to_oriented(q, self.full_layer_size());
        let m = self.layer_magnification();
        DVec2::new(p.x / m[0], p.y / m[1])
    }

    /// Inverse of [`Tile::oriented_to_ideal`].
    pub fn ideal_to_oriented(&self, q: DVec2, wh: [u32; 2]) -> DVec2 {
        let [w, h] = wh.map(|v| v as f64);
        let (u, v) = match self.rotation.0 {
            0 => (q.x, q.y),
            1 => (q.y, h - q.x),
            2 => (w - q.x, h - q.y),
            _ => (w - q.y, q.x),
        };
        DVec2::new(
            if self.flip_x { w - u } else { u },
            if self.flip_y { h - v } else { v },
        )
    }

    /// Layer coordinates -> monitor pixel coordinates (continuous).
    pub fn layer_to_monitor(&self, p: DVec2) -> DVec2 {
        let o = DVec2::new(self.origin[0] as f64, self.origin[1] as f64);
        self.warp.apply(self.layer_to_ideal(p)) + o
    }

    /// Monitor pixel coordinates -> layer coordinates (may fall outside the layer).
    pub fn monitor_to_layer(&self, m: DVec2) -> DVec2 {
        let o = DVec2::new(self.origin[0] as f64, self.origin[1] as f64);
        self.ideal_to_layer(self.warp.apply_inverse(m - o))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_round_trips() {
        for turns in 0..4 {
            for flips in 0..4 {
                let t = Tile {
                    eye: 0,
                    plane: 0,
                    origin: [10, 20],
                    size: if turns % 2 == 1 { [30, 50] } else { [50, 30] },
                    flip_x: flips & 1 != 0,
                    flip_y: flips & 2 != 0,
                    rotation: QuarterTurns(turns),
                    warp: Homography::identity(),
                    layer_divisor: 1,
                };
                assert_eq!(t.layer_size(), [50, 30]);
                let p = DVec2::new(3.25, 17.5);
                let q = t.layer_to_ideal(p);
                assert!(
                    q.x >= 0.0 && q.y >= 0.0 && q.x <= t.size[0] as f64 && q.y <= t.size[1] as f64
                );
                assert!((t.monitor_to_layer(t.layer_to_monitor(p)) - p).length() < 1e-12);
            }
        }
        // A quarter turn clockwise moves the layer's top-left to the tile's top-right.
        let t = Tile {
            eye: 0,
            plane: 0,
            origin: [0, 0],
            size: [30, 50],
            flip_x: false,
            flip_y: false,
            rotation: QuarterTurns(1),
            warp: Homography::identity(),
            layer_divisor: 1,
        };
        assert_eq!(t.layer_to_ideal(DVec2::ZERO), DVec2::new(30.0, 0.0));
    }

    #[test]
    fn a_divided_layer_covers_the_whole_tile() {
        for turns in 0..4 {
            for flips in 0..4 {
                let t = Tile {
                    eye: 0,
                    plane: 0,
                    origin: [0, 0],
                    size: if turns % 2 == 1 { [31, 51] } else { [51, 31] },
                    flip_x: flips & 1 != 0,
                    flip_y: flips & 2 != 0,
                    rotation: QuarterTurns(turns),
                    warp: Homography::identity(),
                    layer_divisor: 2,
                };
                assert_eq!(t.layer_size(), [26, 16]);
                let [w, h] = t.layer_size().map(|v| v as f64);
                // The layer's corners land on the tile's corners.
                let mut corners: Vec<[i64; 2]> = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
                    .iter()
                    .map(|&(x, y)| {
                        let q = t.layer_to_ideal(DVec2::new(x, y));
                        [q.x.round() as i64, q.y.round() as i64]
                    })
                    .collect();
                corners.sort();
                let (tw, th) = (t.size[0] as i64, t.size[1] as i64);
                assert_eq!(corners, vec![[0, 0], [0, th], [tw, 0], [tw, th]]);
                let p = DVec2::new(3.25, 11.5);
                assert!((t.ideal_to_layer(t.layer_to_ideal(p)) - p).length() < 1e-12);
            }
        }
    }
}
