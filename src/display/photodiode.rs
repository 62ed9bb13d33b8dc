//! Onsets against light (`dioptra timing check`): a photodiode's rising edges
//! (a CSV from any acquisition device, on its own clock) matched to the
//! flash frames of an onset log (`dioptra run --pattern flash:K --onsets`),
//! and what the match says: latency, jitter, flashes missed, edges extra,
//! and the drift between the two clocks. No Vulkan here.
//!
//! The clocks are related by t_diode = c + (1 + drift) · t_onset. The
//! alignment tries each pairing of one of the first flashes with one of the
//! first edges as the offset c, keeps the one that matches most flashes and
//! leaves fewest edges over (a recording that spans the run has no edge
//! left over at the true offset, one at each end at a whole flash off), and
//! between equals the tighter fit (a missed refresh makes the flashes'
//! pattern uneven, which only the true offset follows); then it fits c and
//! drift to the matched pairs by least squares and matches again. On its
//! own clock, a strictly periodic run whose first or last flash the diode
//! missed matches as well one flash off (the counts are right, not which).
//! A flash matches the nearest edge within half the shortest interval
//! between flashes of where the fit puts it.
//!
//! The mean latency needs one clock: with `same_clock` (the diode's times are
//! this machine's CLOCK_MONOTONIC) latency is edge − onset, per flash. On its
//! own clock the offset swallows the mean latency, and only its scatter
//! (jitter about the fit), the drift and the counts are known.

use serde::Serialize;
use std::path::Path;

/// A problem with one of the inputs: the file, the line (1-based; 0 for
/// the whole file) and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct InputError {
    pub file: String,
    pub line: usize,
    pub problem: InputProblem,
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            0 => write!(f, "{}: {}", self.file, self.problem),
            n => write!(f, "{}: line {n}: {}", self.file, self.problem),
        }
    }
}

impl std::error::Error for InputError {}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InputProblem {
    #[error("cannot read: {0}")]
    Read(String),
    #[error("no column {0}")]
    MissingColumn(String),
    #[error("column {column}: '{value}' is not a {expected}")]
    BadValue {
        column: String,
        value: String,
        expected: &'static str,
    },
    #[error("times go backwards ({0} after a later one)")]
    Backwards(f64),
    #[error("no flash frames (was the run given --pattern flash:K?)")]
    NoFlashes,
    #[error("no rising edges")]
    NoEdges,
    #[error("{0}")]
    Csv(String),
}

/// A flash frame of the onset log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flash {
    pub frame: u64,
    /// CLOCK_MONOTONIC ns, light included.
    pub onset_ns: f64,
}

/// Units the diode's time column may name.
const TIME_COLUMNS: [(&str, f64); 4] = [
    ("time_ns", 1.0),
    ("time_us", 1e3),
    ("time_ms", 1e6),
    ("time_s", 1e9),
];

fn read(path: &Path) -> Result<String, InputError> {
    crate::input_file::read_text(path, crate::input_file::MAX_TEXT_BYTES).map_err(|e| InputError {
        file: path.display().to_string(),
        line: 0,
        problem: InputProblem::Read(e.to_string()),
    })
}

/// Rows of a CSV with a header, as (line, fields by column name).
fn rows(
    file: &str,
    text: &str,
) -> Result<(Vec<String>, Vec<(usize, csv::StringRecord)>), InputError> {
    let err = |line: usize, problem| InputError {
        file: file.to_string(),
        line,
        problem,
    };
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = r
        .headers()
        .map_err(|e| err(1, InputProblem::Csv(e.to_string())))?
        .iter()
        .map(String::from)
        .collect();
    let mut out = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line() as usize);
            err(
                line,
                InputProblem::Csv(crate::calibration::error::one_line(&e.to_string())),
            )
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        out.push((line, rec));
    }
    Ok((header, out))
}

fn column(file: &str, header: &[String], name: &str) -> Result<usize, InputError> {
    header.iter().position(|h| h == name).ok_or(InputError {
        file: file.to_string(),
        line: 1,
        problem: InputProblem::MissingColumn(name.to_string()),
    })
}

/// The flash frames of an onset log (CSV, as `dioptra run --onsets` writes it).
pub fn load_flashes(path: &Path) -> Result<Vec<Flash>, InputError> {
    let file = path.display().to_string();
    parse_flashes(&file, &read(path)?)
}

pub fn parse_flashes(file: &str, text: &str) -> Result<Vec<Flash>, InputError> {
    let (header, rows) = rows(file, text)?;
    let [frame, onset, flash] =
        ["frame", "onset_monotonic_ns", "flash"].map(|c| column(file, &header, c));
    let (frame, onset, flash) = (frame?, onset?, flash?);
    let mut out = Vec::new();
    for (line, r) in rows {
        let bad = |column: &str, value: &str, expected| InputError {
            file: file.to_string(),
            line,
            problem: InputProblem::BadValue {
                column: column.to_string(),
                value: value.to_string(),
                expected,
            },
        };
        let is_flash = match &r[flash] {
            "1" => true,
            "0" | "" => false,
            v => return Err(bad("flash", v, "0 or 1")),
        };
        if !is_flash {
            continue;
        }
        let f: u64 = r[frame]
            .parse()
            .map_err(|_| bad("frame", &r[frame], "frame number"))?;
        let t: u64 = r[onset]
            .parse()
            .map_err(|_| bad("onset_monotonic_ns", &r[onset], "time in ns"))?;
        out.push(Flash {
            frame: f,
            onset_ns: t as f64,
        });
    }
    if out.is_empty() {
        return Err(InputError {
            file: file.to_string(),
            line: 0,
            problem: InputProblem::NoFlashes,
        });
    }
    out.sort_by(|a, b| a.onset_ns.total_cmp(&b.onset_ns));
    Ok(out)
}

/// A photodiode's rising edges (ns of its own clock): the first column named
/// `time_ns`, `time_us`, `time_ms` or `time_s`; other columns are ignored.
pub fn load_edges(path: &Path) -> Result<Vec<f64>, InputError> {
    let file = path.display().to_string();
    parse_edges(&file, &read(path)?)
}

pub fn parse_edges(file: &str, text: &str) -> Result<Vec<f64>, InputError> {
    let (header, rows) = rows(file, text)?;
    let (col, name, scale) = header
        .iter()
        .enumerate()
        .find_map(|(i, h)| {
            TIME_COLUMNS
                .iter()
                .find(|(n, _)| n == h)
                .map(|&(n, s)| (i, n, s))
        })
        .ok_or(InputError {
            file: file.to_string(),
            line: 1,
            problem: InputProblem::MissingColumn("time_ns, time_us, time_ms or time_s".into()),
        })?;
    let mut out: Vec<f64> = Vec::with_capacity(rows.len());
    for (line, r) in rows {
        let v: f64 = r[col].parse().unwrap_or(f64::NAN);
        if !v.is_finite() {
            return Err(InputError {
                file: file.to_string(),
                line,
                problem: InputProblem::BadValue {
                    column: name.to_string(),
                    value: r[col].to_string(),
                    expected: "finite number",
                },
            });
        }
        let t = v * scale;
        if out.last().is_some_and(|&p| t < p) {
            return Err(InputError {
                file: file.to_string(),
                line,
                problem: InputProblem::Backwards(v),
            });
        }
        out.push(t);
    }
    if out.is_empty() {
        return Err(InputError {
            file: file.to_string(),
            line: 0,
            problem: InputProblem::NoEdges,
        });
    }
    Ok(out)
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub sd: f64,
    pub max: f64,
}

impl Spread {
    fn of(v: &[f64]) -> Spread {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Spread {
            mean,
            sd,
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// What the check found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TimingReport {
    pub flashes: usize,
    pub edges: usize,
    pub matched: usize,
    /// Flash frames the diode did not see.
    pub missed_frames: Vec<u64>,
    /// Edges (ns of the diode's clock) that match no flash.
    pub extra_edges_ns: Vec<f64>,
    /// The diode clock's rate against CLOCK_MONOTONIC, less 1 (ppm).
    pub drift_ppm: f64,
    /// Edge − onset (ms) per matched flash: only with one clock.
    pub latency_ms: Option<Spread>,
    /// Edges about the fitted line (ms): SD and largest deviation either way.
    pub jitter_sd_ms: f64,
    pub jitter_max_ms: f64,
    pub same_clock: bool,
}

/// Pairs (flash, edge) within `window` of `c + (1 + d) · (onset − o0)`.
fn pair(
    flashes: &[Flash],
    edges: &[f64],
    o0: f64,
    c: f64,
    d: f64,
    window: f64,
) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut used = vec![false; edges.len()];
    for (i, f) in flashes.iter().enumerate() {
        let p = c + (1.0 + d) * (f.onset_ns - o0);
        let k = edges.partition_point(|&t| t < p);
        let best = [k.wrapping_sub(1), k]
            .into_iter()
            .filter(|&j| j < edges.len() && !used[j])
            .min_by(|&a, &b| (edges[a] - p).abs().total_cmp(&(edges[b] - p).abs()));
        if let Some(j) = best.filter(|&j| (edges[j] - p).abs() < window) {
            used[j] = true;
            out.push((i, j));
        }
    }
    out
}

/// Least-squares c and d of t − o0·0 = c + (1 + d) · (o − o0) over `pairs`.
fn fit(flashes: &[Flash], edges: &[f64], o0: f64, pairs: &[(usize, usize)]) -> (f64, f64) {
    let n = pairs.len() as f64;
    let xs: Vec<f64> = pairs
        .iter()
        .map(|&(i, _)| flashes[i].onset_ns - o0)
        .collect();
    let ys: Vec<f64> = pairs.iter().map(|&(_, j)| edges[j]).collect();
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    // One pair, or all at one time: no rate to fit.
    let slope = if pairs.len() > 1 && sxx > 0.0 {
        sxy / sxx
    } else {
        1.0
    };
    (my - slope * mx, slope - 1.0)
}

/// Matches `edges` to `flashes` (both sorted) and reports. `None` if either is empty.
pub fn check(flashes: &[Flash], edges: &[f64], same_clock: bool) -> Option<TimingReport> {
    let o0 = flashes.first()?.onset_ns;
    edges.first()?;
    let min_gap = flashes
        .windows(2)
        .map(|w| w[1].onset_ns - w[0].onset_ns)
        .filter(|&g| g > 0.0)
        .fold(f64::INFINITY, f64::min);
    // One flash: any edge within a second.
    let window = if min_gap.is_finite() {
        min_gap / 2.0
    } else {
        1e9
    };
    // Most flashes matched and fewest edges over; between equals, the
    // tighter fit (on one clock: the smaller mean latency, as a strictly
    // periodic pattern matches as well a whole flash off).
    let score = |p: &[(usize, usize)]| p.len() as i64 * 2 - (edges.len() - p.len()) as i64;
    let tie = |p: &[(usize, usize)]| {
        let d: Vec<f64> = p
            .iter()
            .map(|&(i, j)| edges[j] - flashes[i].onset_ns)
            .collect();
        let s = Spread::of(&d);
        if same_clock {
            s.mean.abs()
        } else {
            s.sd
        }
    };
    let mut best: Option<(i64, f64, Vec<(usize, usize)>)> = None;
    for i in 0..flashes.len().min(4) {
        for j in 0..edges.len().min(8) {
            let c = edges[j] - (flashes[i].onset_ns - o0);
            let p = pair(flashes, edges, o0, c, 0.0, window);
            let (s, t) = (score(&p), tie(&p));
            if best
                .as_ref()
                .is_none_or(|b| s > b.0 || (s == b.0 && t < b.1))
            {
                best = Some((s, t, p));
            }
        }
    }
    let (_, _, mut pairs) = best?;
    // Fit, then match again with the fitted rate (drift moves late flashes).
    for _ in 0..3 {
        let (c, d) = fit(flashes, edges, o0, &pairs);
        pairs = pair(flashes, edges, o0, c, d, window);
    }
    let (c, d) = fit(flashes, edges, o0, &pairs);
    let residual: Vec<f64> = pairs
        .iter()
        .map(|&(i, j)| (edges[j] - (c + (1.0 + d) * (flashes[i].onset_ns - o0))) / 1e6)
        .collect();
    let jitter = Spread::of(&residual);
    let matched_flash: std::collections::HashSet<usize> = pairs.iter().map(|p| p.0).collect();
    let matched_edge: std::collections::HashSet<usize> = pairs.iter().map(|p| p.1).collect();
    let latency = same_clock.then(|| {
        let v: Vec<f64> = pairs
            .iter()
            .map(|&(i, j)| (edges[j] - flashes[i].onset_ns) / 1e6)
            .collect();
        Spread::of(&v)
    });
    Some(TimingReport {
        flashes: flashes.len(),
        edges: edges.len(),
        matched: pairs.len(),
        missed_frames: (0..flashes.len())
            .filter(|i| !matched_flash.contains(i))
            .map(|i| flashes[i].frame)
            .collect(),
        extra_edges_ns: (0..edges.len())
            .filter(|j| !matched_edge.contains(j))
            .map(|j| edges[j])
            .collect(),
        drift_ppm: d * 1e6,
        latency_ms: latency,
        jitter_sd_ms: jitter.sd,
        jitter_max_ms: residual.iter().fold(0.0f64, |m, r| m.max(r.abs())),
        same_clock,
    })
}

impl TimingReport {
    pub fn lines(&self) -> Vec<String> {
        let mut v = vec![format!(
            "{} flashes, {} edges: {} matched, {} flashes missed, {} edges extra",
            self.flashes,
            self.edges,
            self.matched,
            self.missed_frames.len(),
            self.extra_edges_ns.len()
        )];
        match &self.latency_ms {
            Some(l) => v.push(format!(
                "latency (light after logged onset): mean {:.3} ms, SD {:.3} ms, max {:.3} ms",
                l.mean, l.sd, l.max
            )),
            None => v.push(
                "latency: the diode's clock is its own, so its offset hides the mean latency (--same-clock for diode times on this machine's CLOCK_MONOTONIC)".into(),
            ),
        }
        v.push(format!(
            "jitter about the fit: SD {:.3} ms, max {:.3} ms; drift between the clocks {:.2} ppm",
            self.jitter_sd_ms, self.jitter_max_ms, self.drift_ppm
        ));
        if !self.missed_frames.is_empty() {
            v.push(format!("missed flash frames: {:?}", self.missed_frames));
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Flash every 3rd frame of a 25 ms display for `n` flashes, from 10 s.
    fn flashes(n: usize) -> Vec<Flash> {
        (0..n)
            .map(|k| Flash {
                frame: 3 * k as u64,
                onset_ns: 10e9 + k as f64 * 75e6,
            })
            .collect()
    }

    /// A deterministic jitter in [-1, 1].
    fn wobble(k: usize) -> f64 {
        ((k as f64 * 12.9898).sin() * 43758.5453).rem_euclid(1.0) * 2.0 - 1.0
    }

    #[test]
    fn same_clock_gives_the_latency_back() {
        let f = flashes(200);
        let edges: Vec<f64> = f
            .iter()
            .enumerate()
            .map(|(k, x)| x.onset_ns + 12e6 + 0.3e6 * wobble(k))
            .collect();
        let r = check(&f, &edges, true).unwrap();
        assert_eq!(r.matched, 200);
        assert!(r.missed_frames.is_empty() && r.extra_edges_ns.is_empty());
        let l = r.latency_ms.unwrap();
        let v: Vec<f64> = (0..200).map(|k| 12.0 + 0.3 * wobble(k)).collect();
        let want = Spread::of(&v);
        assert!((l.mean - want.mean).abs() < 1e-9, "{l:?} {want:?}");
        assert!((l.sd - want.sd).abs() < 1e-9);
        assert!((l.max - want.max).abs() < 1e-9);
        assert!(r.drift_ppm.abs() < 20.0, "{}", r.drift_ppm);
    }

    #[test]
    fn own_clock_with_drift_offset_a_drop_and_an_extra_edge() {
        let f = flashes(300);
        let drift = 80e-6;
        let offset = 1234.5e9;
        let mut edges: Vec<f64> = f
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != 117)
            .map(|(k, x)| offset + (1.0 + drift) * (x.onset_ns + 9e6) + 0.2e6 * wobble(k))
            .collect();
        // A reflection between two flashes.
        let extra = (edges[50] + edges[51]) / 2.0;
        edges.push(extra);
        edges.sort_by(|a, b| a.total_cmp(b));
        let r = check(&f, &edges, false).unwrap();
        assert_eq!(r.missed_frames, vec![3 * 117]);
        assert_eq!(r.extra_edges_ns, vec![extra]);
        assert_eq!(r.matched, 299);
        // 300 points of ±0.2 ms over 22 s fix the slope to about 1 ppm (1 SD).
        assert!((r.drift_ppm - 80.0).abs() < 5.0, "{}", r.drift_ppm);
        assert!(r.latency_ms.is_none());
        // Residual scatter of ±0.2 ms uniform: SD 0.2/sqrt(3) = 0.115 ms.
        assert!((r.jitter_sd_ms - 0.115).abs() < 0.02, "{}", r.jitter_sd_ms);
        // The largest deviation is the jitter's (0.2 ms) plus the fitted
        // line's own error at the ends (1 ppm over 11 s: about 0.01 ms).
        assert!(
            r.jitter_max_ms <= 0.2 + 0.03 && r.jitter_max_ms > 0.15,
            "{}",
            r.jitter_max_ms
        );
    }

    #[test]
    fn a_first_flash_dropped_does_not_shift_the_match() {
        // A refresh missed after flash 10 makes the pattern aperiodic: a
        // match one flash off has a 25 ms jump in it.
        let f: Vec<Flash> = flashes(40)
            .into_iter()
            .map(|x| Flash {
                onset_ns: x.onset_ns + if x.frame > 30 { 25e6 } else { 0.0 },
                ..x
            })
            .collect();
        let edges: Vec<f64> = f.iter().skip(1).map(|x| x.onset_ns + 5e6 + 7e9).collect();
        let r = check(&f, &edges, false).unwrap();
        assert_eq!(r.missed_frames, vec![0]);
        assert!(r.extra_edges_ns.is_empty());
        assert!(r.jitter_max_ms < 1e-3, "{r:?}");
        // On one clock the smaller latency decides, even when strictly periodic.
        let f = flashes(40);
        let same: Vec<f64> = f.iter().skip(1).map(|x| x.onset_ns + 5e6).collect();
        let r = check(&f, &same, true).unwrap();
        assert_eq!(r.missed_frames, vec![0]);
        assert!((r.latency_ms.unwrap().mean - 5.0).abs() < 1e-9);
    }

    #[test]
    fn diode_times_in_any_unit() {
        let e = parse_edges("d.csv", "channel,time_s\n1,10.5\n1,10.575\n").unwrap();
        assert_eq!(e, vec![10.5e9, 10.575e9]);
        let e = parse_edges("d.csv", "time_us\n10500000\n").unwrap();
        assert_eq!(e, vec![10.5e9]);
    }

    #[test]
    fn bad_diode_files_name_the_line_and_problem() {
        let e = parse_edges("d.csv", "t\n1\n").unwrap_err();
        assert_eq!((e.file.as_str(), e.line), ("d.csv", 1));
        assert!(matches!(e.problem, InputProblem::MissingColumn(_)));
        let e = parse_edges("d.csv", "time_ms\n1\nnan\n").unwrap_err();
        assert_eq!(e.line, 3);
        assert!(matches!(e.problem, InputProblem::BadValue { .. }), "{e}");
        let e = parse_edges("d.csv", "time_ms\n2\n1\n").unwrap_err();
        assert_eq!((e.line, e.problem), (3, InputProblem::Backwards(1.0)));
        let e = parse_edges("d.csv", "time_ms\n").unwrap_err();
        assert_eq!(e.problem, InputProblem::NoEdges);
        assert!(!e.to_string().contains('\n'));
    }

    #[test]
    fn flashes_come_from_the_flash_column() {
        let log = format!(
            "{}\n0,\"a,b\",0,1,100,presentation_time,0,,1,0,t1\n1,x,1,2,200,presentation_time,0,,0,0,\n",
            crate::display::onsets::CSV_HEADER
        );
        let f = parse_flashes("o.csv", &log).unwrap();
        assert_eq!(
            f,
            vec![Flash {
                frame: 0,
                onset_ns: 100.0
            }]
        );
        let none = format!(
            "{}\n0,x,0,1,100,presentation_time,0,,,0,\n",
            crate::display::onsets::CSV_HEADER
        );
        assert_eq!(
            parse_flashes("o.csv", &none).unwrap_err().problem,
            InputProblem::NoFlashes
        );
        let e = parse_flashes("o.csv", "frame,flash\n0,1\n").unwrap_err();
        assert_eq!(
            e.problem,
            InputProblem::MissingColumn("onset_monotonic_ns".into())
        );
    }
}
