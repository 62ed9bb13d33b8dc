//! `builtin:NAME?key=value&...`: a built-in scene's name and its parameters.

use anyhow::{bail, Result};

/// The parameters of one built-in, checked against the keys it knows.
pub struct Params {
    spec: String,
    pub name: String,
    pairs: Vec<(String, String)>,
    known: &'static [&'static str],
}

impl Params {
    /// Splits `NAME?k=v&k=v` (the part after `builtin:`).
    pub fn parse(spec: &str) -> Result<Params> {
        let full = format!("builtin:{spec}");
        let (name, query) = match spec.split_once('?') {
            Some((n, q)) => (n, q),
            None => (spec, ""),
        };
        let mut pairs: Vec<(String, String)> = Vec::new();
        for item in query.split('&').filter(|s| !s.is_empty()) {
            let Some((k, v)) = item.split_once('=') else {
                bail!("{full}: parameter '{item}' is not key=value");
            };
            if pairs.iter().any(|(p, _)| p == k) {
                bail!("{full}: key '{k}' given twice");
            }
            pairs.push((k.to_string(), v.to_string()));
        }
        Ok(Params {
            spec: full,
            name: name.to_string(),
            pairs,
            known: &[],
        })
    }

    /// Declares the keys this built-in takes; any other key is an error.
    pub fn keys(&mut self, known: &'static [&'static str]) -> Result<()> {
        self.known = known;
        for (k, _) in &self.pairs {
            if !known.contains(&k.as_str()) {
                let list = if known.is_empty() {
                    "it takes no keys".to_string()
                } else {
                    format!("keys: {}", known.join(", "))
                };
                bail!(
                    "{}: unknown key '{k}' for builtin:{} ({list})",
                    self.spec,
                    self.name
                );
            }
        }
        Ok(())
    }

    pub fn has(&self, key: &str) -> bool {
        self.pairs.iter().any(|(k, _)| k == key)
    }

    fn raw(&self, key: &str) -> Option<&str> {
        debug_assert!(self.known.contains(&key), "undeclared key {key}");
        self.pairs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    pub fn err(&self, key: &str, msg: impl std::fmt::Display) -> anyhow::Error {
        anyhow::anyhow!("{}: key '{key}': {msg}", self.spec)
    }

    /// A finite number, `default` when absent.
    pub fn f32(&self, key: &str, default: f32) -> Result<f32> {
        match self.raw(key) {
            None => Ok(default),
            Some(v) => match v.parse::<f32>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(self.err(key, format!("'{v}' is not a finite number"))),
            },
        }
    }

    /// A number > 0.
    pub fn positive(&self, key: &str, default: f32) -> Result<f32> {
        let x = self.f32(key, default)?;
        if x <= 0.0 {
            return Err(self.err(key, format!("must be > 0, got {x}")));
        }
        Ok(x)
    }

    /// A number in `lo..=hi`.
    pub fn within(&self, key: &str, default: f32, lo: f32, hi: f32) -> Result<f32> {
        let x = self.f32(key, default)?;
        if !(lo..=hi).contains(&x) {
            return Err(self.err(key, format!("must be in [{lo}, {hi}], got {x}")));
        }
        Ok(x)
    }

    /// A whole number in `lo..=hi`.
    pub fn u64_in(&self, key: &str, default: u64, lo: u64, hi: u64) -> Result<u64> {
        let x = match self.raw(key) {
            None => default,
            Some(v) => v
                .parse::<u64>()
                .map_err(|_| self.err(key, format!("'{v}' is not a whole number")))?,
        };
        if !(lo..=hi).contains(&x) {
            return Err(self.err(key, format!("must be in [{lo}, {hi}], got {x}")));
        }
        Ok(x)
    }

    /// A distance in metres from `distance_m` or `diopters` (not both).
    pub fn distance(&self, default_m: f32) -> Result<f32> {
        match (self.has("distance_m"), self.has("diopters")) {
            (true, true) => Err(self.err("diopters", "give distance_m or diopters, not both")),
            (false, true) => Ok(1.0 / self.positive("diopters", 1.0)?),
            _ => self.positive("distance_m", default_m),
        }
    }
}
