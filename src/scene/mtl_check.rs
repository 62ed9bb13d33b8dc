//! MTL lines tobj 4.0.5 would panic on, found before it reads the file: a
//! colour (`Ka`, `Kd`, `Ks`, `Ke`) with fewer than three values (its
//! `parse_float3` unwraps a short list; found by tests/fuzz.rs, kept as
//! tests/data/fuzz/mtl/short-colour.mtl).

/// The first such line, as `line N: Kd needs three numbers, got 2`.
pub fn check(text: &str) -> Result<(), String> {
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if let Some(key @ ("Ka" | "Kd" | "Ks" | "Ke")) = words.next() {
            let n = words.take(3).count();
            if n < 3 {
                return Err(format!(
                    "line {}: {key} needs three numbers, got {n}",
                    i + 1
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn short_colours_are_found_with_their_line() {
        assert_eq!(super::check("newmtl m\nKd 1 0 0\nKs 0.2 0.2 0.2\n"), Ok(()));
        assert_eq!(
            super::check("newmtl m\nKd 1 0 0\n  Ks 0.2 0\n"),
            Err("line 3: Ks needs three numbers, got 2".into())
        );
        assert_eq!(
            super::check("Ke\n"),
            Err("line 1: Ke needs three numbers, got 0".into())
        );
    }
}
