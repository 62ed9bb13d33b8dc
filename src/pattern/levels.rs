//! `--levels A:B:S` for `run --pattern flat`: the codes a photometer
//! session steps through, A, A + S, ... up to B, and B itself (the white the
//! table must end at) when the steps miss it.

use std::str::FromStr;

#[derive(Clone, Debug, PartialEq)]
pub struct Levels {
    pub codes: Vec<u32>,
}

impl FromStr for Levels {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(':').collect();
        let [a, b, step] = parts[..] else {
            return Err(format!(
                "--levels {s}: expected FIRST:LAST:STEP, e.g. 0:255:17"
            ));
        };
        let num = |v: &str, what: &str| {
            v.parse::<u32>()
                .map_err(|_| format!("--levels {s}: {what} '{v}' is not a whole number"))
        };
        let (a, b, step) = (num(a, "first")?, num(b, "last")?, num(step, "step")?);
        if step == 0 || b < a {
            return Err(format!(
                "--levels {s}: needs FIRST <= LAST and a STEP of at least 1"
            ));
        }
        let mut codes: Vec<u32> = (a..=b).step_by(step as usize).collect();
        if codes.last() != Some(&b) {
            codes.push(b);
        }
        Ok(Levels { codes })
    }
}

/// A photometry run (`run --pattern flat --levels`): which level is shown,
/// until when, and when each was first shown. Each level is held for the
/// hold from its first frame's *shown* time, so a photometer sees it for
/// the whole hold whatever the latency.
pub struct LevelRun {
    patterns: Vec<super::Pattern>,
    hold_ns: u64,
    current: usize,
    until_ns: u64,
    /// (code, its first frame's index).
    first_frames: Vec<(u32, u64)>,
    /// (code, first frame, shown at ns, observed).
    shown: Vec<(u32, u64, u64, bool)>,
}

/// What the run loop does before a frame.
pub enum LevelStep<'a> {
    Keep,
    /// Show this pattern from this frame on.
    Switch(&'a super::Pattern),
    /// The last level's hold is over.
    Done,
}

impl LevelRun {
    /// The levels of `flat` (a `flat:CODE` pattern, its code replaced),
    /// checked against `cal`.
    pub fn new(
        levels: &Levels,
        flat: &super::Pattern,
        cal: &crate::calibration::Calibration,
        hold_ms: u64,
    ) -> Result<Self, String> {
        if !matches!(flat.kind, super::PatternKind::Flat(_)) {
            return Err(
                "--levels: needs --pattern flat:CODE (the code is replaced by each level)".into(),
            );
        }
        if hold_ms == 0 {
            return Err("--hold-ms 0: must be at least 1".into());
        }
        let patterns: Vec<super::Pattern> = levels
            .codes
            .iter()
            .map(|&c| super::Pattern {
                kind: super::PatternKind::Flat(c),
                ..flat.clone()
            })
            .collect();
        for p in &patterns {
            p.check(cal).map_err(|e| e.to_string())?;
        }
        Ok(LevelRun {
            patterns,
            hold_ns: hold_ms * 1_000_000,
            current: 0,
            until_ns: u64::MAX,
            first_frames: Vec::new(),
            shown: Vec::new(),
        })
    }

    pub fn first(&self) -> &super::Pattern {
        &self.patterns[0]
    }

    fn code(&self, i: usize) -> u32 {
        match self.patterns[i].kind {
            super::PatternKind::Flat(c) => c,
            _ => unreachable!("levels are flat patterns"),
        }
    }

    /// Before frame `frame` is planned, at `now_ns`.
    pub fn before_frame(&mut self, frame: u64, now_ns: u64) -> LevelStep<'_> {
        if self.first_frames.is_empty() {
            self.first_frames.push((self.code(0), frame));
            return LevelStep::Keep;
        }
        if now_ns < self.until_ns {
            return LevelStep::Keep;
        }
        if self.current + 1 == self.patterns.len() {
            return LevelStep::Done;
        }
        self.current += 1;
        self.first_frames.push((self.code(self.current), frame));
        self.until_ns = u64::MAX;
        LevelStep::Switch(&self.patterns[self.current])
    }

    /// Frame `index` was shown at `shown_ns` (`observed`: the compositor said so).
    pub fn frame_shown(&mut self, index: u64, shown_ns: u64, observed: bool) {
        if let Some(&(code, f)) = self.first_frames.iter().find(|l| l.1 == index) {
            self.shown.push((code, f, shown_ns, observed));
            if f == self.first_frames.last().unwrap().1 {
                self.until_ns = shown_ns + self.hold_ns;
            }
        }
    }

    /// `--log`: a row per level: its code, the first frame that showed it,
    /// when (ns on the run's clock, as `--stats` gives frame times, and
    /// seconds after the first level), and whether the compositor reported
    /// that time (`observed`) or it was inferred.
    pub fn log_csv(&self) -> String {
        let t0 = self.shown.first().map_or(0, |r| r.2);
        let mut s = String::from("code,frame,shown_ns,shown_s,observed\n");
        for &(code, frame, at, observed) in &self.shown {
            s.push_str(&format!(
                "{code},{frame},{at},{:.6},{observed}\n",
                (at as f64 - t0 as f64) / 1e9
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_and_ends() {
        assert_eq!("0:255:17".parse::<Levels>().unwrap().codes.len(), 16);
        assert_eq!("0:10:4".parse::<Levels>().unwrap().codes, vec![0, 4, 8, 10]);
        assert!("0:255".parse::<Levels>().is_err());
        assert!("0:255:0".parse::<Levels>().is_err());
        assert!("9:3:1".parse::<Levels>().is_err());
    }

    /// Each level is held from its first frame's shown time, not from when
    /// it was rendered; frames every 25 ms, shown 60 ms after they start.
    #[test]
    fn levels_are_held_from_when_they_are_shown() {
        let cal = crate::calibration::Calibration::builtin();
        let flat: super::super::Pattern = "flat:0".parse().unwrap();
        let levels: Levels = "0:255:255".parse().unwrap();
        let mut run = LevelRun::new(&levels, &flat, &cal, 100).unwrap();
        let (period, latency) = (25_000_000u64, 60_000_000u64);
        let mut switches = Vec::new();
        let mut pending: Vec<u64> = Vec::new();
        for frame in 0..40u64 {
            let now = frame * period;
            // Frames shown by now are reported first.
            pending.retain(|&f| {
                let shown = f * period + latency;
                if shown <= now {
                    run.frame_shown(f, shown, true);
                    false
                } else {
                    true
                }
            });
            match run.before_frame(frame, now) {
                LevelStep::Keep => {}
                LevelStep::Switch(_) => switches.push(frame),
                LevelStep::Done => {
                    switches.push(frame);
                    break;
                }
            }
            pending.push(frame);
        }
        // Level 0 (frame 0) shown at 60 ms, held to 160 ms: frame 7 (175 ms)
        // switches; it is shown at 235 ms, held to 335 ms: frame 14 ends.
        assert_eq!(switches, vec![7, 14]);
        let log = run.log_csv();
        assert_eq!(log.lines().count(), 3, "{log}");
        assert!(
            log.lines()
                .nth(2)
                .unwrap()
                .starts_with("255,7,235000000,0.175000,true"),
            "{log}"
        );
        assert!(LevelRun::new(&levels, &"grid".parse().unwrap(), &cal, 100).is_err());
        assert!(LevelRun::new(&"0:300:100".parse().unwrap(), &flat, &cal, 100).is_err());
    }
}
