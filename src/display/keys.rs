//! Key presses, typed live or replayed from a file (`--keys FILE`), so that
//! an interactive session can be tested without a person.
//!
//! The file has one key press per non-empty line, `<frame> <key>`: `frame`
//! is the 0-based number of the presented frame the key arrives at, `key` a
//! name below; `#` starts a comment. Frames never go backwards (two keys on
//! one frame arrive in the file's order).
//!
//! Key names: `Left Right Up Down`, `plus minus bracketleft bracketright`,
//! `space Return Escape`, the letters `a`..`z` and digits `0`..`9`, each
//! optionally with `Shift+` in front (`Shift+Left`).

use std::fmt;
use std::path::Path;

/// A key without its modifier.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BaseKey {
    Left,
    Right,
    Up,
    Down,
    Plus,
    Minus,
    BracketLeft,
    BracketRight,
    Space,
    Return,
    Escape,
    /// `a`..`z` or `0`..`9`.
    Char(char),
}

/// One key as pressed: the key and whether Shift was held.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Key {
    pub base: BaseKey,
    pub shift: bool,
}

const NAMED: [(&str, BaseKey); 11] = [
    ("Left", BaseKey::Left),
    ("Right", BaseKey::Right),
    ("Up", BaseKey::Up),
    ("Down", BaseKey::Down),
    ("plus", BaseKey::Plus),
    ("minus", BaseKey::Minus),
    ("bracketleft", BaseKey::BracketLeft),
    ("bracketright", BaseKey::BracketRight),
    ("space", BaseKey::Space),
    ("Return", BaseKey::Return),
    ("Escape", BaseKey::Escape),
];

impl Key {
    pub fn plain(base: BaseKey) -> Key {
        Key { base, shift: false }
    }

    /// A key by its name (`Shift+Left`, `q`); `None` if there is no such key.
    pub fn from_name(name: &str) -> Option<Key> {
        let (shift, rest) = match name.strip_prefix("Shift+") {
            Some(r) => (true, r),
            None => (false, name),
        };
        let base = NAMED
            .iter()
            .find(|(n, _)| *n == rest)
            .map(|&(_, k)| k)
            .or_else(|| {
                let mut c = rest.chars();
                match (c.next(), c.next()) {
                    (Some(ch), None) if ch.is_ascii_lowercase() || ch.is_ascii_digit() => {
                        Some(BaseKey::Char(ch))
                    }
                    _ => None,
                }
            })?;
        Some(Key { base, shift })
    }

    /// The key winit reports for a press, if it is one of ours. Shifted
    /// letters arrive as capitals and `+` may arrive as Shift+`=`: both are
    /// named as the file names them.
    pub fn from_winit(key: &winit::keyboard::Key, shift: bool) -> Option<Key> {
        use winit::keyboard::{Key as W, NamedKey as N};
        let base = match key {
            W::Named(N::ArrowLeft) => BaseKey::Left,
            W::Named(N::ArrowRight) => BaseKey::Right,
            W::Named(N::ArrowUp) => BaseKey::Up,
            W::Named(N::ArrowDown) => BaseKey::Down,
            W::Named(N::Space) => BaseKey::Space,
            W::Named(N::Enter) => BaseKey::Return,
            W::Named(N::Escape) => BaseKey::Escape,
            W::Character(s) => {
                let mut c = s.chars();
                let ch = match (c.next(), c.next()) {
                    (Some(ch), None) => ch,
                    _ => return None,
                };
                match ch {
                    // `+` is Shift+`=` on most layouts: the key is plus either way.
                    '+' => return Some(Key::plain(BaseKey::Plus)),
                    '-' => BaseKey::Minus,
                    '[' => BaseKey::BracketLeft,
                    ']' => BaseKey::BracketRight,
                    c if c.is_ascii_alphabetic() => BaseKey::Char(c.to_ascii_lowercase()),
                    c if c.is_ascii_digit() => BaseKey::Char(c),
                    _ => return None,
                }
            }
            _ => return None,
        };
        Some(Key { base, shift })
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.shift {
            f.write_str("Shift+")?;
        }
        match self.base {
            BaseKey::Char(c) => write!(f, "{c}"),
            k => f.write_str(NAMED.iter().find(|(_, b)| *b == k).unwrap().0),
        }
    }
}

/// One replayed key press.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KeyPress {
    /// 0-based presented frame number it arrives at.
    pub frame: u64,
    pub key: Key,
}

/// What is wrong with a line of a keys file.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum KeysProblem {
    #[error("cannot read: {0}")]
    Read(String),
    #[error("expected `<frame> <key>`, got '{0}'")]
    Shape(String),
    #[error("bad frame number '{0}' (a whole number from 0)")]
    Frame(String),
    #[error("unknown key '{0}' (Left Right Up Down plus minus bracketleft bracketright space Return Escape a-z 0-9, optionally Shift+)")]
    UnknownKey(String),
    #[error("frame {frame} comes after frame {previous}: frames must not go backwards")]
    Backwards { frame: u64, previous: u64 },
}

/// A keys-file error: the file, the line (1-based; 0 for the whole file) and the problem.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeysError {
    pub file: String,
    pub line: usize,
    pub problem: KeysProblem,
}

impl fmt::Display for KeysError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            0 => write!(f, "{}: {}", self.file, self.problem),
            n => write!(f, "{}: line {n}: {}", self.file, self.problem),
        }
    }
}

impl std::error::Error for KeysError {}

/// Reads a keys file (see the module documentation).
pub fn load(path: &Path) -> Result<Vec<KeyPress>, KeysError> {
    let file = path.display().to_string();
    let text =
        crate::input_file::read_text(path, crate::input_file::MAX_TEXT_BYTES).map_err(|e| {
            KeysError {
                file: file.clone(),
                line: 0,
                problem: KeysProblem::Read(e.to_string()),
            }
        })?;
    parse(&text).map_err(|(line, problem)| KeysError {
        file,
        line,
        problem,
    })
}

/// Parses a keys file's text; an error names the 1-based line.
pub fn parse(text: &str) -> Result<Vec<KeyPress>, (usize, KeysProblem)> {
    let mut out: Vec<KeyPress> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let n = i + 1;
        let fields: Vec<&str> = line.split_whitespace().collect();
        let [frame, key] = fields[..] else {
            return Err((n, KeysProblem::Shape(line.to_string())));
        };
        let frame: u64 = frame
            .parse()
            .map_err(|_| (n, KeysProblem::Frame(frame.to_string())))?;
        let key = Key::from_name(key).ok_or_else(|| (n, KeysProblem::UnknownKey(key.into())))?;
        if let Some(prev) = out.last() {
            if frame < prev.frame {
                return Err((
                    n,
                    KeysProblem::Backwards {
                        frame,
                        previous: prev.frame,
                    },
                ));
            }
        }
        out.push(KeyPress { frame, key });
    }
    Ok(out)
}

/// Hands out replayed key presses as their frames are presented.
#[derive(Clone, Debug, Default)]
pub struct KeyReplay {
    presses: Vec<KeyPress>,
    next: usize,
}

impl KeyReplay {
    pub fn new(presses: Vec<KeyPress>) -> Self {
        KeyReplay { presses, next: 0 }
    }

    /// The keys due by presented frame `frame` not handed out yet, in order.
    pub fn due(&mut self, frame: u64) -> Vec<Key> {
        let start = self.next;
        while self.next < self.presses.len() && self.presses[self.next].frame <= frame {
            self.next += 1;
        }
        self.presses[start..self.next]
            .iter()
            .map(|p| p.key)
            .collect()
    }

    /// Whether every replayed key has been handed out.
    pub fn finished(&self) -> bool {
        self.next == self.presses.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_reads_back_as_itself() {
        let mut names: Vec<String> = NAMED.iter().map(|(n, _)| n.to_string()).collect();
        names.extend(('a'..='z').chain('0'..='9').map(String::from));
        for n in names {
            for name in [n.clone(), format!("Shift+{n}")] {
                let k = Key::from_name(&name).unwrap_or_else(|| panic!("{name}"));
                assert_eq!(k.to_string(), name);
                assert_eq!(k.shift, name.starts_with("Shift+"));
            }
        }
    }

    #[test]
    fn parses_frames_keys_and_comments() {
        let text = "# a session\n\n0 Right\n  3 Shift+Left # fine step\n3 plus\n10 s\n12 q\n";
        let k = parse(text).unwrap();
        let got: Vec<(u64, String)> = k.iter().map(|p| (p.frame, p.key.to_string())).collect();
        assert_eq!(
            got,
            [
                (0, "Right".into()),
                (3, "Shift+Left".into()),
                (3, "plus".into()),
                (10, "s".into()),
                (12, "q".into())
            ]
        );
        assert_eq!(
            k[1].key,
            Key {
                base: BaseKey::Left,
                shift: true
            }
        );
    }

    #[test]
    fn bad_lines_name_their_line_and_problem() {
        assert_eq!(
            parse("0 a\n\n2 Lefty\n").unwrap_err(),
            (3, KeysProblem::UnknownKey("Lefty".into()))
        );
        assert_eq!(
            parse("-1 a").unwrap_err(),
            (1, KeysProblem::Frame("-1".into()))
        );
        assert_eq!(
            parse("1.5 a").unwrap_err(),
            (1, KeysProblem::Frame("1.5".into()))
        );
        assert_eq!(parse("7").unwrap_err(), (1, KeysProblem::Shape("7".into())));
        assert_eq!(
            parse("7 a b").unwrap_err(),
            (1, KeysProblem::Shape("7 a b".into()))
        );
        assert_eq!(
            parse("5 a\n4 b").unwrap_err(),
            (
                2,
                KeysProblem::Backwards {
                    frame: 4,
                    previous: 5
                }
            )
        );
        // Capitals and shift spelt otherwise are not key names.
        for bad in ["A", "shift+a", "Shift+", "Shift+Shift+a", "left", "+"] {
            assert_eq!(
                parse(&format!("0 {bad}")).unwrap_err(),
                (1, KeysProblem::UnknownKey(bad.into())),
                "{bad}"
            );
        }
    }

    #[test]
    fn a_missing_file_is_one_error_naming_it() {
        let e = load(Path::new("/nonexistent/keys.txt")).unwrap_err();
        assert_eq!(e.file, "/nonexistent/keys.txt");
        assert_eq!(e.line, 0);
        assert!(matches!(e.problem, KeysProblem::Read(_)));
        assert!(!e.to_string().contains('\n'));
    }

    #[test]
    fn replay_hands_each_key_out_once_at_its_frame() {
        let mut r = KeyReplay::new(parse("2 a\n2 b\n5 c\n").unwrap());
        let names = |v: Vec<Key>| v.iter().map(|k| k.to_string()).collect::<Vec<_>>();
        assert!(r.due(0).is_empty());
        assert!(r.due(1).is_empty());
        assert_eq!(names(r.due(2)), ["a", "b"]);
        assert!(r.due(2).is_empty());
        // A frame skipped over (e.g. polled late) still delivers its keys.
        assert_eq!(names(r.due(9)), ["c"]);
        assert!(r.finished());
    }

    #[test]
    fn winit_keys_map_to_the_file_names() {
        use winit::keyboard::{Key as W, NamedKey as N};
        let k = |w: W, shift| Key::from_winit(&w, shift).map(|k| k.to_string());
        assert_eq!(
            k(W::Named(N::ArrowLeft), true).as_deref(),
            Some("Shift+Left")
        );
        assert_eq!(
            k(W::Character("A".into()), true).as_deref(),
            Some("Shift+a")
        );
        assert_eq!(k(W::Character("+".into()), true).as_deref(), Some("plus"));
        assert_eq!(
            k(W::Character("[".into()), false).as_deref(),
            Some("bracketleft")
        );
        assert_eq!(k(W::Named(N::Enter), false).as_deref(), Some("Return"));
        assert_eq!(k(W::Character("é".into()), false), None);
        assert_eq!(k(W::Named(N::F1), false), None);
    }
}
