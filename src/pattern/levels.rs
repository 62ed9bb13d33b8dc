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
}
