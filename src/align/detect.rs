//! Bright spots in a photo: a threshold above the background, 8-connected
//! components, and each spot's sub-pixel centroid weighted by its light
//! above the background over its bounding box and a margin (so the blurred
//! tails below the threshold count too, evenly on every side).

use glam::DVec2;

/// A grey photo, linear in light as far as the camera is (values 0..1).
pub struct Photo {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<f64>,
}

impl Photo {
    /// A photo file as grey, 16 bits to 0..1; an unreadable one is a
    /// [`super::PhotoProblem::Unreadable`] naming it.
    pub fn load(path: &std::path::Path) -> Result<Photo, super::PhotoError> {
        let img = image::open(path).map_err(|e| super::PhotoError {
            photo: path.display().to_string(),
            kind: super::PhotoProblem::Unreadable,
            problem: format!("cannot read: {e}"),
        })?;
        let g = img.to_luma16();
        Ok(Photo {
            width: g.width() as usize,
            height: g.height() as usize,
            pixels: g.as_raw().iter().map(|&v| v as f64 / 65535.0).collect(),
        })
    }
}

#[derive(Clone, Debug)]
pub struct Spot {
    /// Pixel centres at +0.5, as on the monitor.
    pub centroid: DVec2,
    /// Pixels above the threshold.
    pub area: usize,
    /// Light above the background, summed.
    pub light: f64,
    /// Bounding box: min x, min y, max x, max y (inclusive).
    pub bbox: [usize; 4],
}

impl Spot {
    /// Area over bounding-box area: near π/4 for a disc, small for a line.
    pub fn fill(&self) -> f64 {
        let w = (self.bbox[2] - self.bbox[0] + 1) as f64;
        let h = (self.bbox[3] - self.bbox[1] + 1) as f64;
        self.area as f64 / (w * h)
    }

    pub fn aspect(&self) -> f64 {
        let w = (self.bbox[2] - self.bbox[0] + 1) as f64;
        let h = (self.bbox[3] - self.bbox[1] + 1) as f64;
        w.max(h) / w.min(h)
    }
}

/// What the threshold was made of, for messages.
#[derive(Clone, Copy, Debug)]
pub struct Levels {
    pub background: f64,
    pub noise: f64,
    pub peak: f64,
    pub threshold: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The photo's background (median), its noise (1.4826 × the median absolute
/// deviation) and a threshold halfway from the background to the bright
/// end (the 99.9th percentile), but at least 6 noise deviations above it.
pub fn levels(photo: &Photo) -> Levels {
    // A subsample is enough for the statistics.
    let step = (photo.pixels.len() / 200_000).max(1);
    let sample: Vec<f64> = photo.pixels.iter().step_by(step).copied().collect();
    let background = median(sample.clone());
    let noise = 1.4826 * median(sample.iter().map(|v| (v - background).abs()).collect());
    let mut sorted = photo.pixels.clone();
    sorted.sort_by(f64::total_cmp);
    let peak = sorted[((sorted.len() - 1) as f64 * 0.999) as usize];
    let threshold = (background + 0.5 * (peak - background)).max(background + 6.0 * noise);
    Levels {
        background,
        noise,
        peak,
        threshold,
    }
}

pub fn spots(photo: &Photo, lv: &Levels) -> Vec<Spot> {
    let (w, h) = (photo.width, photo.height);
    let mut label = vec![u32::MAX; w * h];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if label[start] != u32::MAX || photo.pixels[start] <= lv.threshold {
            continue;
        }
        let id = out.len() as u32;
        let (mut area, mut bbox) = (0usize, [usize::MAX, usize::MAX, 0, 0]);
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            area += 1;
            bbox = [
                bbox[0].min(x),
                bbox[1].min(y),
                bbox[2].max(x),
                bbox[3].max(y),
            ];
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if label[j] == u32::MAX && photo.pixels[j] > lv.threshold {
                        label[j] = id;
                        stack.push(j);
                    }
                }
            }
        }
        // The centroid over the box and a margin as wide as the spot's
        // radius (at least 2 px), light above the background only.
        let margin = ((bbox[2] - bbox[0]).max(bbox[3] - bbox[1]) / 2).max(2);
        let (x0, y0) = (
            bbox[0].saturating_sub(margin),
            bbox[1].saturating_sub(margin),
        );
        let (x1, y1) = ((bbox[2] + margin).min(w - 1), (bbox[3] + margin).min(h - 1));
        let (mut sum, mut moment) = (0.0, DVec2::ZERO);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let i = y * w + x;
                // Another spot's light is not this one's.
                if label[i] != u32::MAX && label[i] != id {
                    continue;
                }
                let v = photo.pixels[i] - lv.background;
                sum += v;
                moment += DVec2::new(x as f64 + 0.5, y as f64 + 0.5) * v;
            }
        }
        let centroid = if sum > 0.0 {
            moment / sum
        } else {
            DVec2::new(
                (bbox[0] + bbox[2]) as f64 / 2.0 + 0.5,
                (bbox[1] + bbox[3]) as f64 / 2.0 + 0.5,
            )
        };
        out.push(Spot {
            centroid,
            area,
            light: sum,
            bbox,
        });
    }
    out
}
